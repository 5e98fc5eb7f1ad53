"""Offline analysis speed of a recorded bag (``railvib analyze BAG``), as a multiple of real time.

Writes a bag like a campaign's: 4 three-axis sensors (12 channels) at 2048 Hz in 50 ms chunks,
tram-like bursts every 90 s, ``--minutes`` long (serialized with rclpy, written by railvib's
BagWriter), then runs the live comparator's core over it without DDS, as a user's first run:
in a fresh Python process, timed from before ``import railvib.analyze`` (imports, the numba
kernels loaded from their cache) to the report (``realtime_factor``); then again in this process,
warm (``realtime_factor_warm``). The bag was just written, so it is in the page cache.
``realtime_factor_cpu`` and ``realtime_factor_warm_cpu``: the same over CPU seconds instead of wall-clock
seconds (what a core to itself would give; the machine is often shared).

    ./run python bench/replay.py [--minutes 10]
"""
import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from railvib_msgs.msg import VibrationChunk  # noqa: E402

from railvib.analyze import analyze_bag  # noqa: E402
from railvib.evaluation import EvaluationSettings  # noqa: E402
from railvib.io.bag_writer import BagWriter  # noqa: E402
from nodes.ros_util import to_stamp  # noqa: E402

FS, N = 2048.0, 102


def write_bag(path, minutes, seed=5, t0=1.8e9):
    """A bag of ``minutes`` of 4 three-axis sensors from ``t0`` [s, epoch]; returns its seconds."""
    rng = np.random.default_rng(seed)
    w = BagWriter(path)
    sensors = [f"s{i}" for i in range(4)]
    for s in sensors:
        w.add_topic(f"/railvib/sensors/{s}", "railvib_msgs/msg/VibrationChunk", [])
    n_chunks = int(minutes * 60 * FS / N)
    tb = np.arange(int(6 * FS)) / FS
    burst = 3e-3 * np.exp(-((tb - 3) / 1.0) ** 2) * np.sin(2 * np.pi * 12 * tb)
    for k in range(n_chunks):
        t = t0 + k * N / FS
        for s in sensors:
            v = 2e-5 * rng.standard_normal((3, N))
            i = int((t - t0) % 90.0 * FS)
            if i < burst.size:
                seg = burst[i:i + N]
                v[0, :seg.size] += seg
            m = VibrationChunk(sensor_id=s, axes=["z", "x", "y"], sample_rate=FS, sequence=k,
                               samples_per_axis=N, quantity="velocity", unit="m/s")
            m.header.stamp = to_stamp(t)
            m.header.frame_id = "foundation"
            m.samples = v.astype(np.float32).ravel()
            w.write(f"/railvib/sensors/{s}", serialize_message(m), int(t * 1e9))
    w.close()
    return n_chunks * N / FS


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="railvib-replay-")
    bag = os.path.join(tmp, "bench")
    print(f"writing a {args.minutes:g} min bag (12 channels at {FS:g} Hz) ...", flush=True)
    seconds = write_bag(bag, args.minutes)
    size = sum(os.path.getsize(os.path.join(bag, f)) for f in os.listdir(bag))
    code = ("import time, sys, json; t = time.perf_counter(); from railvib.analyze import analyze_bag; "
            "from railvib.evaluation import EvaluationSettings; rep = analyze_bag(sys.argv[1], EvaluationSettings()); "
            "print(json.dumps({'s': time.perf_counter() - t, 'alarms': len(rep['alarms'])}))")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", code, bag], cwd=root, capture_output=True, text=True, check=True)
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime   # the whole fresh process, start-up included
    dt = json.loads(out.stdout.strip().splitlines()[-1])["s"]
    analyze_bag(bag, EvaluationSettings())  # warm: this process has run it once
    t, tc = time.perf_counter(), time.process_time()
    rep = analyze_bag(bag, EvaluationSettings())
    dt_warm, cpu_warm = time.perf_counter() - t, time.process_time() - tc
    shutil.rmtree(tmp)
    print(f"analyzed {seconds:.0f} s of recording ({size / 1e6:.1f} MB, {len(rep['channels'])} channels, "
          f"{len(rep['alarms'])} alarms, {len(rep['passages'])} passages) in {dt:.2f} s cold "
          f"(a fresh process), {dt_warm:.2f} s warm")
    print(json.dumps({"realtime_factor": round(seconds / dt, 1), "realtime_factor_warm": round(seconds / dt_warm, 1),
                      "realtime_factor_cpu": round(seconds / cpu, 1), "realtime_factor_warm_cpu": round(seconds / cpu_warm, 1),
                      "seconds": seconds, "channels": len(rep["channels"]), "bag_mb": round(size / 1e6, 2),
                      "load_1min": round(os.getloadavg()[0], 2)}))


if __name__ == "__main__":
    main()
