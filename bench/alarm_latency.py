"""Alarm latency through the real nodes: 12 channels at 2048 Hz, UDP device → sensor_driver →
comparator → a separate alarm subscriber process.

A generator (this script) streams 4 three-axis sensors as Raspberry-Shake-style UDP datagrams
(50 ms blocks, stamped with the wall clock at the first sample, formatted beforehand and sent
together when the block's last sample is due, as a device sends a block it has; the next block is
formatted 25 ms later, so that the generator, which shares the two cores with the nodes, does not
take them while the nodes judge the block just sent — a device has a processor of its own). Every 1.5 s one
sensor (in turn) gets an 8 Hz burst of 8 mm/s on one axis, above the DIN 4150-3 line 2
foundation limit of 5 mm/s, placed so that its first sample above the limit
falls at a uniformly random sample of its 50 ms chunk (``onset_phase: "uniform"``: the alarm
waits for the rest of the chunk, up to a whole chunk). The nodes run with their defaults.
Latency = time the subscriber received the ALARM − time of the first sample above the limit
(known to the generator). ``pipeline_*``: from the end of the chunk whose samples raised the alarm
(its stamp's chunk) to the ALARM received; ``judged_a_chunk_later``: onsets whose alarm came from the
next chunk (the DIN 4150-3 frequency needs the burst's peak). Lost chunks: the comparator's count of sequence gaps on /diagnostics
and the driver's gap count, each summed over the sensors.

    ./run python bench/alarm_latency.py [--minutes 10] [--comparator-param NAME:=VALUE ...]
"""
import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FS = 2048.0
BLOCK = 102          # samples per datagram ≈ 50 ms (the chunk length at 2048 Hz is 102 samples)
SENSORS = [f"s{i}" for i in range(4)]
AXES = ["z", "x", "y"]
LIMIT = 5e-3


def start(args, env, stdout=subprocess.DEVNULL, log=None):
    """A node process; its log goes to a file (a pipe nobody reads would fill and stall it)."""
    return subprocess.Popen([sys.executable, *args], cwd=ROOT, env=env, stdout=stdout,
                            stderr=log or subprocess.DEVNULL, text=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--comparator-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="a comparator parameter away from its default, for finding where time goes "
                         "(the figure of record uses none)")
    args = ap.parse_args()
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    tmp = tempfile.mkdtemp(prefix="railvib-bench-")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    lines = [f"device: bench\nchunk_s: {BLOCK / FS:.9f}\nbackend: {{type: udp, host: 127.0.0.1, port: {port}, "
             f"sample_rate_hz: {FS}}}\nsensors:"]
    for s in SENSORS:
        lines.append(f"  - id: {s}\n    kind: geophone\n    axes:")
        for a in AXES:
            lines.append(f"      - {{axis: {a}, channel: {s}{a.upper()}, calibration: {{input: geophone, "
                         f"volts_per_count: 1.0, sensitivity: 1.0e6}}}}")
    sens = os.path.join(tmp, "sensors.yaml")
    open(sens, "w").write("\n".join(lines) + "\n")
    alarms_path = os.path.join(tmp, "alarms.jsonl")
    diag_path = os.path.join(tmp, "diag.jsonl")
    logs = {n: open(os.path.join(tmp, f"{n}.log"), "w") for n in ("comparator", "driver")}
    cparams = [x for p in args.comparator_param for x in ("-p", p)]
    procs = [start(["-m", "nodes.comparator", *(["--ros-args", *cparams] if cparams else [])], env,
                   log=logs["comparator"]),
             start(["-m", "nodes.echo", "/railvib/alarms"], env, open(alarms_path, "w")),
             start(["-m", "nodes.echo", "/diagnostics"], env, open(diag_path, "w")),
             start(["-m", "nodes.sensor_driver", "--ros-args", "-p", f"sensors_file:={sens}"], env, log=logs["driver"])]
    time.sleep(6.0)  # processes up and discovered
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
    rng = np.random.default_rng(1)
    t_start = time.time() + 0.5
    duration = args.minutes * 60.0
    n_blocks = int(duration * FS / BLOCK)
    truth = []                       # (sensor, axis, t_first_exceeding)
    burst_every = int(1.5 * FS / BLOCK)
    burst_t = np.arange(int(0.5 * FS)) / FS
    burst = 8e-3 * np.sin(2 * np.pi * 8.0 * burst_t + 0.2)
    first = int(np.argmax(np.abs(burst) > LIMIT))  # the burst's first sample above the limit
    active = {}                       # (sensor, axis) -> absolute sample index where its burst starts
    print(f"streaming {len(SENSORS) * len(AXES)} channels at {FS:g} Hz for {duration:.0f} s ...", flush=True)
    for b in range(n_blocks):
        t0 = t_start + b * BLOCK / FS
        due = t0 + BLOCK / FS
        if b % burst_every == burst_every - 1 and b + 1 < n_blocks:  # schedule the next block's onset
            k = ((b + 1) // burst_every) % len(SENSORS)
            axis = AXES[((b + 1) // burst_every // len(SENSORS)) % len(AXES)]
            onset = (b + 1) * BLOCK + int(rng.integers(0, BLOCK))  # uniform within the chunk
            active[(SENSORS[k], axis)] = onset - first
            truth.append((SENSORS[k], axis, t_start + onset / FS))
        grams = []  # the block's datagrams, formatted before it is due: a device sends at once
        for s in SENSORS:
            for a in AXES:
                v = 2e-5 * rng.standard_normal(BLOCK)
                key = (s, a)
                if key in active:
                    i = b * BLOCK - active[key]          # burst sample at this block's first sample
                    lo, hi = max(i, 0), min(i + BLOCK, burst.size)
                    if hi > lo:
                        v[lo - i:hi - i] += burst[lo:hi]
                    if i + BLOCK >= burst.size:
                        del active[key]
                counts = np.round(v * 1e6).astype(int)  # sensitivity 1e6 counts per m/s
                grams.append(("{'%s%s', %.6f, %s}" % (s, a.upper(), t0, ", ".join(map(str, counts)))).encode())
        now = time.time()
        if due > now:
            time.sleep(due - now)
        for g in grams:
            tx.sendto(g, ("127.0.0.1", port))
        # the next block is formatted in the second half of this one: a device formats on its own
        # processor; this one shares the laptop's two cores with the nodes judging the block just sent
        quiet = due + 0.5 * BLOCK / FS - time.time()
        if quiet > 0:
            time.sleep(quiet)
        if b % int(60 * FS / BLOCK) == 0 and b:
            print(f"  {b * BLOCK / FS / 60:.0f} of {duration / 60:.0f} min", flush=True)
    time.sleep(4.0)
    died = [p.args[2] for p in procs if p.poll() is not None]
    for p in procs[::-1]:
        p.terminate()
    for p in procs:
        p.wait(20)
    for name, fh in logs.items():
        fh.close()
        if any(name in d for d in died):
            print(f"{name} died during the run; its log: {fh.name}", file=sys.stderr)
    alarms = [json.loads(x) for x in open(alarms_path) if x.strip()]
    got = {}
    for a in alarms:
        m = a["msg"]
        if m["severity"] == 2 and m["standard"] == "DIN 4150-3":
            stamp = m["header"]["stamp"]["sec"] + m["header"]["stamp"]["nanosec"] * 1e-9
            got.setdefault((m["sensor_id"], m["axis"]), []).append((stamp, a["t_rx"]))
    lat, stamp_err, missed = [], [], 0
    pipeline, later = [], 0          # end of the judged chunk → ALARM received [s]; onsets judged a chunk later
    for s, a, t_first in truth:
        cand = [(st, rx) for st, rx in got.get((s, a), []) if abs(st - t_first) < 0.2]
        if not cand:
            missed += 1
            continue
        st, rx = cand[0]
        lat.append(rx - t_first)
        stamp_err.append(st - t_first)
        judged = int((st - t_start) * FS + 0.5) // BLOCK      # the chunk whose samples raised the alarm
        pipeline.append(rx - (t_start + (judged + 1) * BLOCK / FS))
        later += judged > int((t_first - t_start) * FS + 0.5) // BLOCK
    lost_by, gaps_by = {}, {}         # cumulative counts: the largest per sensor, summed over sensors
    for x in open(diag_path):
        for st in json.loads(x)["msg"]["status"]:
            vals = {kv["key"]: kv["value"] for kv in st["values"]}
            if st["name"].startswith("railvib comparator: sensor"):
                lost_by[st["name"]] = max(lost_by.get(st["name"], 0), int(vals.get("lost_chunks", 0)))
            if st["name"].startswith("railvib sensor "):
                gaps_by[st["name"]] = max(gaps_by.get(st["name"], 0), int(vals.get("gaps", 0)))
    lost, gaps = sum(lost_by.values()), sum(gaps_by.values())
    lat_ms = np.array(lat) * 1e3
    res = {"latency_p50_ms": round(float(np.percentile(lat_ms, 50)), 2) if lat else None,
           "latency_p99_ms": round(float(np.percentile(lat_ms, 99)), 2) if lat else None,
           "latency_max_ms": round(float(lat_ms.max()), 2) if lat else None,
           "chunk_ms": round(BLOCK / FS * 1e3, 2), "exceedances": len(truth), "alarms_matched": len(lat),
           "pipeline_p50_ms": round(float(np.percentile(pipeline, 50)) * 1e3, 2) if pipeline else None,
           "pipeline_p99_ms": round(float(np.percentile(pipeline, 99)) * 1e3, 2) if pipeline else None,
           "judged_a_chunk_later": later,
           "alarms_missed": missed, "max_stamp_error_ms": round(float(np.max(np.abs(stamp_err))) * 1e3, 3) if lat else None,
           "chunks_lost": lost, "driver_gaps": gaps, "processes_died": died, "channels": len(SENSORS) * len(AXES), "fs_hz": FS,
           "minutes": args.minutes, "onset_phase": "uniform", "comparator_params": args.comparator_param,
           "p99_within_chunk_plus_10ms": bool(lat) and float(np.percentile(lat_ms, 99)) <= BLOCK / FS * 1e3 + 10.0}
    print(f"{len(truth)} exceedances, {len(lat)} alarms matched; latency p50 {res['latency_p50_ms']} ms, "
          f"p99 {res['latency_p99_ms']} ms (chunk {res['chunk_ms']} ms); chunks lost {lost}, driver gaps {gaps}")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
