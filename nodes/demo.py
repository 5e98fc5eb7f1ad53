"""``railvib demo``: the main job end to end on this machine, in about half a minute.

1. writes a demo recording: two geophones (foundation z, top floor x) at 2048 Hz, 16 s, with the
   six axle impacts of a T2006 tram at 30 km/h over a rail joint (seed 001: 0.98 … 2.99 s after
   the first axle reaches the joint), each a decaying 12 Hz (foundation) / 18 Hz (top floor) ground
   response; the foundation peak exceeds the DIN 4150-3 line 2 limit of 5 mm/s;
2. starts the campaign graph with ``railvib up``: a ``sensor_driver`` replaying the file at real-time
   pace over DDS, the ``comparator``, the ``simulator`` (predicted wheel/rail forces for each detected
   passage: T2006 at 30 km/h over a 1 mm × 5 mm pulse joint) and the ``recorder`` (MCAP bag), while an
   alarm subscriber records /railvib/alarms, /railvib/passages and /railvib/forces as JSON lines;
3. shows the bag (``railvib bag info``), analyzes it offline, analyzes the recording file and draws
   the figures.

Everything lands in ``bags/demo/``.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
T2006_IMPACTS_S = (0.98, 1.19, 1.89, 2.09, 2.79, 2.99)  # seed 001, 30 km/h


def demo_record(path: pathlib.Path, fs_hz=2048.0, duration_s=16.0, t_first_s=5.0, seed=2026):
    """Write the demo CSV (time, geo_found_z, geo_top_x) in m/s; returns the path."""
    t = np.arange(int(duration_s * fs_hz)) / fs_hz
    rng = np.random.default_rng(seed)
    cols = {}
    for name, f_hz, amp, zeta in (("geo_found_z", 12.0, 7.0e-3, 0.08), ("geo_top_x", 18.0, 3.0e-3, 0.05)):
        v = 3e-6 * rng.standard_normal(t.size)
        w = 2 * np.pi * f_hz
        for k, ti in enumerate(T2006_IMPACTS_S):
            tau = t - (t_first_s + ti)
            on = tau >= 0
            a = amp * (1.0 if k % 2 == 0 else 0.8)
            v[on] += a * np.exp(-zeta * w * tau[on]) * np.sin(w * np.sqrt(1 - zeta ** 2) * tau[on])
        cols[name] = v
    data = np.column_stack([t, cols["geo_found_z"], cols["geo_top_x"]])
    np.savetxt(path, data, delimiter=",", header="time,geo_found_z,geo_top_x", comments="", fmt="%.9g")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="railvib demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "bags" / "demo")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    rec = demo_record(out / "demo_recording.csv")
    (out / "sensors.yaml").write_text(f"""device: demo_daq
chunk_s: 0.05
backend: {{type: file, path: {rec.name}, pace: realtime, epoch_s: {time.time():.3f}}}
sensors:
  - id: geo_found
    kind: geophone
    location: foundation
    axes: [{{axis: z, channel: geo_found_z, calibration: {{input: velocity, unit: m/s}}}}]
  - id: geo_top
    kind: geophone
    location: top_floor
    axes: [{{axis: x, channel: geo_top_x, calibration: {{input: velocity, unit: m/s}}}}]
""")
    (out / "campaign.yaml").write_text(f"""campaign: demo
description: railvib demo - replay of a synthetic T2006 passage over a joint
nodes:
  - {{name: recorder, node: recorder, params: {{campaign: demo, bags_dir: {out / "bags"}}}}}
  - {{name: daq1, node: sensor_driver, params: {{sensors_file: sensors.yaml}}}}
  - {{name: comparator, node: comparator, params: {{line: 2, location: foundation, area: residential,
     period: day, source: surface_tram, campaign: demo}}}}
  - {{name: simulator, node: simulator, params: {{vehicle: t2006, track: ballasted, speed_kmh: 30.0,
     defect_type: pulse, defect_height_mm: 1.0, defect_length_mm: 5.0, defect_id: joint_demo}}}}
""")
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    alarms_path = out / "alarms.jsonl"
    print(f"railvib demo: recording {rec} (16 s), campaign {out / 'campaign.yaml'}", flush=True)
    with open(alarms_path, "w") as alarms_fh:
        sub = subprocess.Popen([sys.executable, "-m", "nodes.echo", "/railvib/alarms", "/railvib/passages",
                                "/railvib/forces"],
                               stdout=alarms_fh, cwd=ROOT, env=env)
        up = subprocess.run([sys.executable, "-m", "railvib.cli", "up", str(out / "campaign.yaml"),
                             "--duration", "22"], cwd=ROOT, env=env)
        time.sleep(1.0)
        sub.terminate()
        sub.wait(10)
    if up.returncode != 0:
        print(f"railvib demo: railvib up failed with exit code {up.returncode}", file=sys.stderr)
        return up.returncode
    events = [json.loads(x) for x in alarms_path.read_text().splitlines() if x.strip()]
    sev = {0: "INFO", 1: "WARNING", 2: "ALARM", 3: "CLEAR"}
    print(f"\nrailvib demo: {len(events)} messages received by the alarm subscriber ({alarms_path}):")
    for e in events:
        if e["topic"] == "/railvib/alarms":
            print(f"  {sev[e['msg']['severity']]:<8} {e['msg']['text']}")
        elif e["topic"] == "/railvib/forces":
            m = e["msg"]
            peaks = ", ".join(f"{w['peak_force'] / 1e3:.0f}" for w in m["wheelsets"])
            print(f"  FORCES   {m['passage_id']}: {m['vehicle']} at {m['speed'] * 3.6:.0f} km/h over "
                  f"{m['defect']['type']} {m['defect']['height'] * 1e3:g} mm: wheelset peaks {peaks} kN "
                  f"(static {m['static_wheel_load'] / 1e3:.1f} kN)")
        else:
            m = e["msg"]
            peaks = ", ".join(f"{s['sensor_id']}/{s['axis']} {s['measured_ppv'] * 1e3:.2f} mm/s" for s in m["sensors"])
            print(f"  PASSAGE  {m['passage_id']}: {peaks}")
    bags = sorted((out / "bags" / "demo").iterdir())
    if bags:
        print(f"\nrailvib demo: the campaign's bag ({bags[-1]}):")
        from railvib.bag_cli import main as bag
        bag(["info", str(bags[-1])])
        print("\nrailvib demo: the bag analyzed offline (the live comparator's core, no DDS)")
        from railvib.analyze import main as analyze
        analyze([str(bags[-1])])
    print("\nrailvib demo: the recording file analyzed (DIN 4150-2 with one cycle per passage, 12 trams/h)")
    from railvib.analyze import main as analyze
    code = analyze([str(rec), "--cycles", "passage", "--trains-per-hour", "12", "--plot", str(out / "analysis.png")])
    print(f"\nrailvib demo: figures in {out / 'analysis.png'}")
    return code


if __name__ == "__main__":
    sys.exit(main())
