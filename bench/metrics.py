"""Benchmark of the metrics core: 24 channels at 2048 Hz, one hour, on one core.

KB_F, KB_FTm, PPV, dominant frequency and VdB through the streaming API (``--chunk-s`` chunks,
default 1 s, and always the live chain's 50 ms), the batch API, and — in the same run, for
comparison — the obvious plain scipy chain of the KB part alone (sosfilt with state for the band
limits and the KB weighting, lfilter with state for the running mean square, running maxima of
KB_F and |v|) streamed in the same chunks, as multiples of real time. Prints its figures; the
last line is one JSON object. Each figure is the best of ``--repeat`` runs, by the wall clock
and (keys ``*_cpu``) by this process's CPU time, which other processes on a shared machine
disturb far less.

    ./run python bench/metrics.py [--minutes 60] [--channels 24] [--fs 2048] [--chunk-s 1] [--repeat 1]
"""
import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import math  # noqa: E402

import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from railvib.signal.meter import VibrationMeter, analyze_record  # noqa: E402
from railvib.standards import din4150_2, din45669_1  # noqa: E402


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


def plain_scipy(v, fs, step):
    """KB_Fmax and PPV [m/s] per channel by plain scipy.signal, streamed in chunks of ``step``."""
    sos = din45669_1.weighting_sos(fs)
    a = math.exp(-1.0 / (fs * din4150_2.TAU_S))
    b_ms, a_ms = [1.0 - a], [1.0, -a]
    n_ch = v.shape[0]
    zi = np.zeros((sos.shape[0], n_ch, 2))
    zm = np.zeros((n_ch, 1))
    kbmax2 = np.zeros(n_ch)
    ppv = np.zeros(n_ch)
    for i in range(0, v.shape[1], step):
        x = v[:, i:i + step].astype(np.float64)
        ppv = np.maximum(ppv, np.abs(x).max(axis=1))
        y, zi = signal.sosfilt(sos, x * 1e3, axis=1, zi=zi)
        s2, zm = signal.lfilter(b_ms, a_ms, y * y, axis=1, zi=zm)
        kbmax2 = np.maximum(kbmax2, s2.max(axis=1))
    return np.sqrt(kbmax2), ppv


def timed(fn, repeat):
    """fn()'s result and its best wall-clock and CPU seconds over ``repeat`` runs."""
    wall = cpu = math.inf
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
    return out, wall, cpu


def stream(v, fs, names, step):
    """Results of the meter fed in chunks of ``step`` samples."""
    meter = VibrationMeter(fs, names)
    for i in range(0, v.shape[1], step):
        meter.feed(v[:, i:i + step])
    return meter.results()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--channels", type=int, default=24)
    ap.add_argument("--fs", type=float, default=2048.0)
    ap.add_argument("--chunk-s", type=float, default=1.0, help="streaming chunk [s] (default 1; 0.05 is always run too)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each measurement, the best counts (default 1)")
    args = ap.parse_args()
    if not (args.chunk_s > 0 and args.minutes > 0 and args.channels > 0 and args.fs >= 200 and args.repeat >= 1):
        ap.error("--chunk-s and --minutes must be > 0, --channels and --repeat >= 1, --fs >= 200 Hz")
    fs, n_ch, seconds = args.fs, args.channels, args.minutes * 60
    names = [f"ch{i:02d}" for i in range(n_ch)]
    print(f"generating {n_ch} channels x {seconds:.0f} s at {fs:g} Hz ...", flush=True)
    v = synthetic(n_ch, fs, seconds)
    analyze_record(v[:, :4096], fs, names)  # compile / load the kernel before timing

    step = max(1, int(round(args.chunk_s * fs)))
    step50 = int(round(0.05 * fs))  # the live chain's chunk (102 samples at 2048 Hz)
    rep = args.repeat
    stream_res, t_stream, c_stream = timed(lambda: stream(v, fs, names, step), rep)
    print(f"  streaming in {step}-sample chunks: {seconds / t_stream:.0f}x real time", flush=True)
    res50, t_50, c_50 = timed(lambda: stream(v, fs, names, step50), rep)
    print(f"  streaming in {step50}-sample chunks: {seconds / t_50:.0f}x real time", flush=True)
    batch_res, t_batch, c_batch = timed(lambda: analyze_record(v, fs, names), rep)
    (kb_sp, ppv_sp), t_plain, c_plain = timed(lambda: plain_scipy(v, fs, step), rep)
    worst = max(abs(r[c].kb_fmax / batch_res[c].kb_fmax - 1) for r in (stream_res, res50) for c in names)
    # the plain chain computes KB_Fmax the same way: it must agree (a check of the bench itself)
    plain_dev = max(max(abs(kb_sp[i] / batch_res[c].kb_fmax - 1), abs(ppv_sp[i] / batch_res[c].ppv_m_s - 1))
                    for i, c in enumerate(names))
    print(f"streaming ({step} samples): {t_stream:.2f} s ({seconds / t_stream:.0f}x real time), "
          f"50 ms: {t_50:.2f} s ({seconds / t_50:.0f}x), batch: {t_batch:.2f} s ({seconds / t_batch:.0f}x), "
          f"plain scipy KB chain ({step} samples): {t_plain:.2f} s ({seconds / t_plain:.0f}x); "
          f"max relative KB_Fmax difference stream/batch {worst:.1e}, plain scipy/meter {plain_dev:.1e}")
    print(json.dumps({"realtime_factor_stream": round(seconds / t_stream, 1),
                      "realtime_factor_stream_50ms": round(seconds / t_50, 1),
                      "realtime_factor_batch": round(seconds / t_batch, 1),
                      "plain_scipy_realtime_factor": round(seconds / t_plain, 1),
                      "stream_over_batch_time": round(t_stream / t_batch, 3),
                      "realtime_factor_stream_cpu": round(seconds / c_stream, 1),
                      "realtime_factor_stream_50ms_cpu": round(seconds / c_50, 1),
                      "realtime_factor_batch_cpu": round(seconds / c_batch, 1),
                      "plain_scipy_realtime_factor_cpu": round(seconds / c_plain, 1),
                      "repeat": rep,
                      "chunk_s": step / fs, "channels": n_ch, "fs_hz": fs, "seconds": seconds,
                      "max_rel_diff_stream_batch": worst, "max_rel_diff_plain_scipy": plain_dev,
                      "load_1min": round(os.getloadavg()[0], 2)}))


if __name__ == "__main__":
    main()
