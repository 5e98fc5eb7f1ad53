"""Soak: 12 channels (4 three-axis geophones) at 2048 Hz for N minutes through the real
sensor_driver (file backend, real-time pace, looping a 60 s record with one passage per lap),
comparator and recorder over DDS, in their own domain with localhost discovery.

    ./run python bench/soak.py [--minutes 30] [--domain D] [--keep DIR]

Prints per-node figures and ends with one JSON line:
``{"chunks_lost", "chunks_recorded", "chunks_expected", "rss_growth_mb", "rss_mb", "cpu_percent",
"minutes"}``. chunks_lost: per sensor, the chunk sequence numbers missing between the first and
the last chunk in the bag (read with the mcap library), summed. rss_growth_mb: per node, RSS at
the end minus RSS after the first minute [MiB]; the JSON value is the largest, per node in
``rss_growth_mb_per_node``. cpu_percent: per node, CPU time / wall time over the whole run [%]
(100 = one core).
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

FS = 2048.0
SENSORS = ("s0", "s1", "s2", "s3")
AXES = ("x", "y", "z")
LAP_S = 60.0
TICK = os.sysconf("SC_CLK_TCK")


def write_record(folder: str) -> str:
    """A 60 s NPZ record of 12 channels [m/s]: noise plus one 3 mm/s passage at 30 s."""
    from tests.helpers.records import burst
    t = np.arange(int(LAP_S * FS)) / FS
    chans = {}
    for i, s in enumerate(SENSORS):
        for j, a in enumerate(AXES):
            _t, v = burst(FS, LAP_S, 3e-3 / (1 + j), f_hz=12.0 + i, at_s=30.0, width_s=1.5, seed=1 + 3 * i + j)
            chans[f"{s}_{a}"] = v
    path = os.path.join(folder, "soak.npz")
    np.savez(path, time=t, **chans)
    return path


def write_sensors(folder: str, record: str) -> str:
    lines = ["device: soak_daq", "chunk_s: 0.05",
             f"backend: {{type: file, path: {record}, pace: realtime, loop: true}}", "sensors:"]
    for s in SENSORS:
        lines += [f"  - id: {s}", "    kind: geophone", "    location: foundation", "    axes:"]
        lines += [f"      - {{axis: {a}, channel: {s}_{a}, calibration: {{input: velocity, unit: m/s}}}}" for a in AXES]
    path = os.path.join(folder, "sensors.yaml")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path


def proc_stat(pid: int):
    """(CPU seconds, RSS MiB) of a process from /proc."""
    with open(f"/proc/{pid}/stat") as fh:
        f = fh.read().rsplit(")", 1)[1].split()
    cpu = (int(f[11]) + int(f[12])) / TICK
    with open(f"/proc/{pid}/status") as fh:
        rss = next(int(x.split()[1]) for x in fh if x.startswith("VmRSS:")) / 1024.0
    return cpu, rss


def stop_nodes(procs: dict, timeout_s: float) -> None:
    """SIGINT the driver, then the comparator, then the recorder (last: it gets everything), each
    killed if it does not end within ``timeout_s`` [s]; 2 s after the driver for the rest to arrive."""
    for name in ("sensor_driver", "comparator", "recorder"):
        p = procs.get(name)
        if p and p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if name == "sensor_driver":
            time.sleep(2.0)


def count_bag(bag_root: str):
    """{sensor: (unique chunks, expected from first to last sequence)} from the MCAP files."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    seqs = {s: set() for s in SENSORS}
    for dirpath, _d, files in os.walk(bag_root):
        for name in sorted(files):
            if not name.endswith(".mcap"):
                continue
            with open(os.path.join(dirpath, name), "rb") as fh:
                reader = make_reader(fh, decoder_factories=[DecoderFactory()])
                for _s, _c, _m, msg in reader.iter_decoded_messages(topics=[f"/railvib/sensors/{s}" for s in SENSORS]):
                    seqs[msg.sensor_id].add(msg.sequence)
    return {s: (len(v), (max(v) - min(v) + 1) if v else 0) for s, v in seqs.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="soak duration [min] (default 30)")
    ap.add_argument("--domain", type=int, default=60 + os.getpid() % 40, help="ROS_DOMAIN_ID (default 60..99)")
    ap.add_argument("--keep", default="", help="keep the bag in this folder")
    args = ap.parse_args(argv)
    if not args.minutes > 0:
        print("soak: --minutes: expected a number > 0", file=sys.stderr)
        return 2
    tmp = tempfile.mkdtemp(prefix="railvib-soak-")
    bags = args.keep or os.path.join(tmp, "bags")
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_STATIC_PEERS="", ROS_LOG_DIR=os.path.join(tmp, "ros_log"), PYTHONUNBUFFERED="1")
    sensors = write_sensors(tmp, write_record(tmp))

    def node(module, **params):
        cmd = [sys.executable, "-m", module, "--ros-args", "-r", f"__node:={module.split('.')[-1]}"]
        for k, v in params.items():
            cmd += ["-p", f"{k}:={v}"]
        return subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=open(os.path.join(tmp, module + ".err"), "w"))
    procs = {}
    try:
        procs["recorder"] = node("nodes.recorder", campaign="soak", bags_dir=bags)
        procs["comparator"] = node("nodes.comparator", campaign="soak")
        time.sleep(3.0)
        procs["sensor_driver"] = node("nodes.sensor_driver", sensors_file=sensors)
        t0 = time.monotonic()
        start = {n: proc_stat(p.pid) for n, p in procs.items()}
        after_1min = None
        t_end = t0 + args.minutes * 60.0
        while time.monotonic() < t_end:
            time.sleep(min(5.0, max(0.0, t_end - time.monotonic())))
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                print(f"soak: {', '.join(dead)} ended early (exit {[procs[n].returncode for n in dead]}); "
                      f"see {tmp}", file=sys.stderr)
                return 1
            if after_1min is None and time.monotonic() - t0 >= 60.0:
                after_1min = {n: proc_stat(p.pid)[1] for n, p in procs.items()}
        wall = time.monotonic() - t0
        end = {n: proc_stat(p.pid) for n, p in procs.items()}
        if after_1min is None:
            after_1min = {n: s[1] for n, s in start.items()}
    finally:
        stop_nodes(procs, 30.0)
    counts = count_bag(bags)
    lost = sum(exp - got for got, exp in counts.values())
    cpu = {n: round(100.0 * (end[n][0] - start[n][0]) / wall, 1) for n in procs}
    growth = {n: round(end[n][1] - after_1min[n], 1) for n in procs}
    for n in procs:
        print(f"{n}: CPU {cpu[n]} %, RSS {end[n][1]:.1f} MiB (growth after the first minute {growth[n]:+.1f} MiB)")
    for s, (got, exp) in counts.items():
        print(f"/railvib/sensors/{s}: {got} of {exp} chunks in the bag")
    print(json.dumps({"chunks_lost": lost, "chunks_recorded": sum(g for g, _ in counts.values()),
                      "chunks_expected": sum(e for _, e in counts.values()),
                      "rss_growth_mb": max(growth.values()), "rss_growth_mb_per_node": growth,
                      "rss_mb": {n: round(end[n][1], 1) for n in procs}, "cpu_percent": cpu,
                      "minutes": round(wall / 60.0, 2)}))
    if not args.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
