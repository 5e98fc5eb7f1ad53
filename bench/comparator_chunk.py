"""Cost of the comparator core per 50 ms chunk (the live hot path), with everything of issue 12 on:
per-axis DIN 4150-3, alarm levels, clock periods, interval records, preview content, DIN 45672-2
buffering. 12 triaxial sensors at 1024 Hz, 10 min of sample time with a passage every 60 s.

    ./run python bench/comparator_chunk.py      # prints figures, then one JSON line
"""
import json
import time

import numpy as np

from railvib.monitoring.comparator import ChunkIn, Comparator, ComparatorSettings


def main(minutes=10.0, sensors=12, fs=1024.0, chunk_s=0.05):
    n = int(round(chunk_s * fs))
    rng = np.random.default_rng(1)
    s = ComparatorSettings(period_mode="clock", time_zone="Europe/Berlin", interval_s=60.0, vehicles=(),
                           estimate_in_process=False)
    c = Comparator(s)
    c.process(ChunkIn("warm", 0.0, fs, ["z"], np.zeros((1, n)), 0))   # numba compile outside the figures
    est = []
    t0 = 1.78e9
    k_total = int(minutes * 60 / chunk_s)
    per_chunk = []
    passages = 0
    tt = np.arange(n) / fs
    for k in range(k_total):
        t = t0 + k * chunk_s
        loud = (k * chunk_s) % 60 < 4
        for i in range(sensors):
            x = 2e-5 * rng.standard_normal((3, n))
            if loud:
                x += 4e-3 * np.sin(2 * np.pi * 12 * (tt + k * chunk_s))
            a = time.perf_counter()
            _al, _m, p = c.process(ChunkIn(f"s{i}", t, fs, ["x", "y", "z"], x, k))
            c.take_previews(), c.take_onsets(), c.take_intervals(), c.take_periods()
            per_chunk.append(time.perf_counter() - a)
            passages += len(p)
            for po in p:              # the node runs this in its worker thread, not on the chunk
                a = time.perf_counter()
                c.estimate(po)
                est.append(time.perf_counter() - a)
    ms = np.array(per_chunk) * 1e3
    wall = ms.sum() / 1e3
    out = {"sensors": sensors, "fs_hz": fs, "chunk_s": chunk_s, "chunks": len(ms), "passages": passages,
           "per_chunk_mean_ms": float(ms.mean()), "per_chunk_p99_ms": float(np.percentile(ms, 99)),
           "per_chunk_max_ms": float(ms.max()), "realtime_factor": minutes * 60 / wall,
           "passage_end_mean_ms": float(np.mean(est) * 1e3) if est else None}
    print(f"{len(ms)} chunks of {sensors} triaxial sensors: mean {out['per_chunk_mean_ms']:.3f} ms, "
          f"p99 {out['per_chunk_p99_ms']:.3f} ms, max {out['per_chunk_max_ms']:.2f} ms per chunk "
          f"; {out['realtime_factor']:.0f}x real time; per passage end (12 sensors x 3 axes: DIN 45672-2, VdB; "
          f"worker thread) {out['passage_end_mean_ms']:.0f} ms")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
