"""Scale: how many channels at 2048 Hz one machine carries through the real nodes.

For each channel count (default 1, 12, 48, 96) the real sensor_driver (file backend, real-time
pace, looping a 60 s record), comparator and recorder run over DDS in their own domain with
localhost discovery for ``--minutes`` (default 2). Three-axis sensors (one axis for 1 channel),
50 ms chunks, node defaults.

Per run: CPU of each node (CPU time / wall time, 100 = one core, from /proc), losses (per sensor
the chunk sequence numbers missing between the first and the last chunk in the bag, summed) and
the lag behind the sample clock, both from the bag (its log time is the recorder's receive
time; the replay is stamped from the wall clock at the driver's start, and lags count from the
smallest chunk lag, the driver's start-up offset): sensor chunks, log time − (stamp + 50 ms),
through the driver; /railvib/metrics, log time − stamp (the end of the metrics interval),
through the comparator. "Real time" for a
count: nothing lost, the comparator and the recorder each under 100 % of a core and the p99
comparator lag under 1 s.

    ./run python bench/scale.py [--minutes 2] [--channels 1,12,48,96]

Ends with one JSON line: ``{"channels", "comparator_cpu_percent", "recorder_cpu_percent",
"driver_cpu_percent", "lost", "lag_p99_s", "metrics_lag_p99_s", "max_channels_realtime"}``
(lists in the order of ``channels``).
"""
import argparse
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from soak import proc_stat, stop_nodes  # noqa: E402

FS = 2048.0
CHUNK_S = 0.05
LAP_S = 60.0


def layout(n_channels: int):
    """[(sensor id, axes)]: three-axis sensors, the last one with the remaining axes."""
    out, k = [], 0
    while k < n_channels:
        axes = ("z", "x", "y")[:min(3, n_channels - k)]
        out.append((f"s{len(out)}", axes))
        k += len(axes)
    return out


def write_inputs(folder: str, sensors, epoch_s: float) -> str:
    """A 60 s NPZ record (noise, one 3 mm/s burst at 30 s per channel) and its sensors file."""
    rng = np.random.default_rng(96)
    t = np.arange(int(LAP_S * FS)) / FS
    env = 3e-3 * np.exp(-((t - 30.0) / 1.5) ** 2)
    chans = {}
    for i, (s, axes) in enumerate(sensors):
        for a in axes:
            chans[f"{s}_{a}"] = (2e-5 * rng.standard_normal(t.size) + env * np.sin(2 * np.pi * (10 + i % 20) * t))
    rec = os.path.join(folder, "scale.npz")
    np.savez(rec, time=t, **chans)
    lines = ["device: scale_daq", f"chunk_s: {CHUNK_S}",
             f"backend: {{type: file, path: {rec}, pace: realtime, loop: true, epoch_s: {epoch_s:.3f}}}", "sensors:"]
    for s, axes in sensors:
        lines += [f"  - id: {s}", "    kind: geophone", "    location: foundation", "    axes:"]
        lines += [f"      - {{axis: {a}, channel: {s}_{a}, calibration: {{input: velocity, unit: m/s}}}}" for a in axes]
    path = os.path.join(folder, "sensors.yaml")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path


def read_bag(bag_root: str, sensors):
    """(chunks lost, chunk lags [s], metrics lags [s]) from the MCAP files, without decoding
    whole messages: the CDR header stamp (after the 4-byte encapsulation) and, for chunks, the
    sequence number found by decoding only the chunk topics' messages."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    seqs = {s: set() for s, _ in sensors}
    lag, mlag = [], []
    chunk_topics = {f"/railvib/sensors/{s}" for s, _ in sensors}
    for dirpath, _d, files in os.walk(bag_root):
        for name in sorted(files):
            if not name.endswith(".mcap"):
                continue
            with open(os.path.join(dirpath, name), "rb") as fh:
                reader = make_reader(fh, decoder_factories=[DecoderFactory()])
                for _s, ch, msg, dec in reader.iter_decoded_messages(topics=sorted(chunk_topics)):
                    seqs[dec.sensor_id].add(dec.sequence)
                    stamp = dec.header.stamp.sec + dec.header.stamp.nanosec * 1e-9
                    lag.append(msg.log_time * 1e-9 - stamp - dec.samples_per_axis / dec.sample_rate)
            with open(os.path.join(dirpath, name), "rb") as fh:
                for _s, ch, msg in make_reader(fh).iter_messages(topics=["/railvib/metrics"]):
                    sec, nsec = struct.unpack_from("<iI", msg.data, 4)
                    mlag.append(msg.log_time * 1e-9 - (sec + nsec * 1e-9))
    lost = sum((max(v) - min(v) + 1 - len(v)) if v else 0 for v in seqs.values())
    missing = [s for s, v in seqs.items() if not v]
    return lost, np.array(lag), np.array(mlag), missing


def run_one(n_channels: int, minutes: float, domain: int):
    """One run: {"cpu": {node: %}, "lost", "lag_p99_s", "metrics_lag_p99_s", ...}."""
    sensors = layout(n_channels)
    tmp = tempfile.mkdtemp(prefix=f"railvib-scale-{n_channels}-")
    bags = os.path.join(tmp, "bags")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_STATIC_PEERS="", ROS_LOG_DIR=os.path.join(tmp, "ros_log"), PYTHONUNBUFFERED="1")

    def node(module, **params):
        cmd = [sys.executable, "-m", module, "--ros-args", "-r", f"__node:={module.split('.')[-1]}"]
        for k, v in params.items():
            cmd += ["-p", f"{k}:={v}"]
        return subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=open(os.path.join(tmp, module + ".err"), "w"))
    procs = {}
    died = []
    try:
        procs["recorder"] = node("nodes.recorder", campaign="scale", bags_dir=bags)
        procs["comparator"] = node("nodes.comparator", campaign="scale")
        time.sleep(3.0)
        sens = write_inputs(tmp, sensors, time.time())  # stamps from now on: the sample clock ≈ the wall clock
        procs["sensor_driver"] = node("nodes.sensor_driver", sensors_file=sens)
        time.sleep(5.0)  # started and discovered: CPU counted from here
        t0 = time.monotonic()
        start = {n: proc_stat(p.pid) for n, p in procs.items()}
        t_end = t0 + minutes * 60.0
        while time.monotonic() < t_end and not died:
            time.sleep(min(2.0, max(0.0, t_end - time.monotonic())))
            died = [n for n, p in procs.items() if p.poll() is not None]
        wall = time.monotonic() - t0
        end = {n: (proc_stat(p.pid) if p.poll() is None else start[n]) for n, p in procs.items()}
    finally:
        stop_nodes(procs, 60.0)
    lost, lag, mlag, missing = read_bag(bags, sensors)
    cpu = {n: round(100.0 * (end[n][0] - start[n][0]) / wall, 1) for n in procs}
    # the replay's clock starts when the driver's backend does, a second or two after the epoch
    # given: lags count from the smallest chunk lag seen (the driver's start-up offset)
    off = float(lag.min()) if lag.size else 0.0
    res = {"channels": n_channels, "cpu": cpu, "lost": int(lost), "died": died, "sensors_missing": missing,
           "lag_p99_s": round(float(np.percentile(lag - off, 99)), 4) if lag.size else None,
           "metrics_lag_p99_s": round(float(np.percentile(mlag - off, 99)), 4) if mlag.size else None,
           "startup_offset_s": round(off, 3),
           "chunks": int(lag.size)}
    res["realtime"] = (not died and not missing and lost == 0 and cpu["comparator"] < 100 and cpu["recorder"] < 100
                       and res["metrics_lag_p99_s"] is not None and res["metrics_lag_p99_s"] < 1.0)
    if res["realtime"]:
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        res["logs"] = tmp
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=2.0, help="per channel count [min] (default 2)")
    ap.add_argument("--channels", default="1,12,48,96", help="comma list of channel counts (default 1,12,48,96)")
    ap.add_argument("--domain", type=int, default=100 + os.getpid() % 50, help="ROS_DOMAIN_ID (default 100..149)")
    args = ap.parse_args(argv)
    try:
        counts = [int(x) for x in args.channels.split(",") if x.strip()]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1 or not args.minutes > 0:
        print("scale: --channels: expected a comma list of integers >= 1; --minutes: a number > 0", file=sys.stderr)
        return 2
    rows = []
    for n in counts:
        load = os.getloadavg()[0]
        r = run_one(n, args.minutes, args.domain)
        r["load_1min_before"] = round(load, 2)
        rows.append(r)
        print(f"{n} channels: CPU {r['cpu']}, lost {r['lost']}, chunk lag p99 {r['lag_p99_s']} s, metrics lag p99 "
              f"{r['metrics_lag_p99_s']} s, real time: {r['realtime']}" + (f" (logs in {r['logs']})" if "logs" in r else ""),
              flush=True)
    ok = [r["channels"] for r in rows if r["realtime"]]
    print(json.dumps({"channels": counts,
                      "comparator_cpu_percent": [r["cpu"]["comparator"] for r in rows],
                      "recorder_cpu_percent": [r["cpu"]["recorder"] for r in rows],
                      "driver_cpu_percent": [r["cpu"]["sensor_driver"] for r in rows],
                      "lost": [r["lost"] for r in rows],
                      "lag_p99_s": [r["lag_p99_s"] for r in rows],
                      "metrics_lag_p99_s": [r["metrics_lag_p99_s"] for r in rows],
                      "max_channels_realtime": max(ok) if ok else 0,
                      "minutes": args.minutes,
                      "load_1min_before": [r["load_1min_before"] for r in rows]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
