"""Benchmark of the metrics core: 24 channels at 2048 Hz, one hour, on one core.

KB_F, KB_FTm, PPV, dominant frequency and VdB through the streaming API (1 s chunks) and the
batch API, as multiples of real time. Prints its figures; the last line is one JSON object.

    ./run python bench/metrics.py [--minutes 60] [--channels 24] [--fs 2048]
"""
import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from railvib.signal.meter import VibrationMeter, analyze_record  # noqa: E402


def synthetic(n_ch, fs, seconds, seed=2026):
    """Noise floor plus a tram-like burst every 90 s, float32 as sensor chunks carry it [m/s]."""
    rng = np.random.default_rng(seed)
    n = int(seconds * fs)
    v = (2e-5 * rng.standard_normal((n_ch, n))).astype(np.float32)
    t = np.arange(int(8 * fs)) / fs
    for start in range(30, int(seconds) - 10, 90):
        f = rng.uniform(8, 40, (n_ch, 1))
        b = 2e-3 * np.exp(-((t - 4) / 1.2) ** 2) * np.sin(2 * np.pi * f * t)
        i = int(start * fs)
        v[:, i:i + t.size] += b.astype(np.float32)
    return v


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--channels", type=int, default=24)
    ap.add_argument("--fs", type=float, default=2048.0)
    args = ap.parse_args()
    fs, n_ch, seconds = args.fs, args.channels, args.minutes * 60
    names = [f"ch{i:02d}" for i in range(n_ch)]
    print(f"generating {n_ch} channels x {seconds:.0f} s at {fs:g} Hz ...", flush=True)
    v = synthetic(n_ch, fs, seconds)
    analyze_record(v[:, :4096], fs, names)  # compile / load the kernel before timing

    step = int(fs)
    meter = VibrationMeter(fs, names)
    t = time.perf_counter()
    for k, i in enumerate(range(0, v.shape[1], step)):
        meter.feed(v[:, i:i + step])
        if k % 600 == 599:
            print(f"  streaming: {(k + 1) / 60:.0f} of {seconds / 60:.0f} min", flush=True)
    stream_res = meter.results()
    t_stream = time.perf_counter() - t

    t = time.perf_counter()
    batch_res = analyze_record(v, fs, names)
    t_batch = time.perf_counter() - t

    worst = max(abs(stream_res[c].kb_fmax / batch_res[c].kb_fmax - 1) for c in names)
    print(f"streaming: {t_stream:.2f} s ({seconds / t_stream:.0f}x real time), "
          f"batch: {t_batch:.2f} s ({seconds / t_batch:.0f}x real time), "
          f"max relative KB_Fmax difference stream/batch {worst:.1e}")
    print(json.dumps({"realtime_factor_stream": round(seconds / t_stream, 1),
                      "realtime_factor_batch": round(seconds / t_batch, 1),
                      "stream_over_batch_time": round(t_stream / t_batch, 3),
                      "channels": n_ch, "fs_hz": fs, "seconds": seconds,
                      "max_rel_diff_stream_batch": worst}))


if __name__ == "__main__":
    main()
