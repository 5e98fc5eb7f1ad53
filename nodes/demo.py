"""``railvib demo``: the main job end to end on this machine, in about half a minute.

1. makes a demo site: the wheel/rail forces of a T2006 tram at 30 km/h over a 1 mm × 5 mm pulse
   joint (railvib.physics) pass through a modal model of ground and building (below) into a 16 s
   two-geophone "recording" at 2048 Hz (foundation z, top floor x); a drop-weight test at the joint
   through the same model gives railvib the data to estimate the transfer mobilities
   (``railvib mobility``) — the model itself stays hidden from railvib, as a real site would;
2. starts the campaign graph with ``railvib up``: a ``sensor_driver`` replaying the file at real-time
   pace over DDS, the ``comparator``, the ``simulator`` (for each detected passage the predicted
   wheel/rail forces and, through the measured mobilities, the predicted PPV and KB_Fmax at the
   receivers: the hybrid method) and the ``recorder`` (MCAP bag), while an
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
FS_HZ = 2048.0

# The demo site's ground and building, as modal sums of the velocity mobility (velocity per unit force
# at the defect): M(s) = Σ a s / (s² + 2ζωs + ω²) [(m/s)/N, a in 1/kg]. The foundation peaks near
# 21–23 Hz as the sites of seed 001 (fig. 4); the top floor adds an 18 Hz floor mode. This stands in
# for the real site: it makes both the "measured" records and the drop-weight test, and railvib never
# sees it — it estimates the mobility from the drop test, as in the field.
GROUND = {
    "geo_found/z": [(22.0, 0.12, 7.0e-5), (12.0, 0.2, 2.3e-5)],
    "geo_top/x": [(18.0, 0.05, 0.9e-5), (22.0, 0.12, 0.6e-5)],
}


def ground_response(force_n, fs_hz):
    """Velocity [m/s] at every demo receiver for a force [N] at the defect (time domain, scipy lsim)."""
    from scipy import signal
    t = np.arange(force_n.size) / fs_hz
    out = {}
    for name, modes in GROUND.items():
        v = np.zeros_like(t)
        for f0, zeta, a in modes:
            w = 2 * np.pi * f0
            sysd = signal.cont2discrete(([a, 0.0], [1.0, 2 * zeta * w, w * w]), 1.0 / fs_hz, method="bilinear")
            v += signal.lfilter(np.ravel(sysd[0]), np.ravel(sysd[1]), force_n)
        out[name] = v
    return out


def drop_test(path: pathlib.Path, rng):
    """A drop-weight test at the joint: 6 hits of a 50 kg mass from 1 m on an elastomer pad (3 MN/m:
    a 13 ms half-sine of about 54 kN), 3 s apart; force and receiver velocities with sensor noise."""
    n = int(20 * FS_HZ)
    t = np.arange(n) / FS_HZ
    force = np.zeros(n)
    m, k, h = 50.0, 3e6, 1.0
    dur = np.pi * np.sqrt(m / k)
    for i, t0 in enumerate(np.arange(1.0, 19.0, 3.0)):
        peak = np.sqrt(2 * 9.81 * h * rng.uniform(0.9, 1.1)) * np.sqrt(k * m)
        on = (t >= t0) & (t < t0 + dur)
        force[on] += peak * np.sin(np.pi * (t[on] - t0) / dur)
    vel = ground_response(force, FS_HZ)
    cols = [t, force + 30.0 * rng.standard_normal(n)]
    for name in GROUND:
        cols.append(vel[name] + 2e-6 * rng.standard_normal(n))
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(["time", "force", *GROUND]),
               comments="", fmt="%.9g")
    return path


def demo_record(path: pathlib.Path, duration_s=16.0, t_lead_s=4.0, seed=2026):
    """The "measured" recording: a T2006 at 30 km/h over the 1 mm × 5 mm pulse joint (the physics model),
    its dynamic wheel/rail force through the demo ground, plus sensor noise. Columns in m/s."""
    from railvib.prediction.predict import force_record
    from railvib.physics import Defect, simulate_passage
    res = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3), 30 / 3.6)
    dyn = force_record(res, FS_HZ).total_dynamic_force_n()  # both rails
    n = int(duration_s * FS_HZ)
    force = np.zeros(n)
    i0 = int(t_lead_s * FS_HZ)
    force[i0:i0 + dyn.size] = dyn[: n - i0]
    vel = ground_response(force, FS_HZ)
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS_HZ
    data = np.column_stack([t] + [vel[k] + 3e-6 * rng.standard_normal(n) for k in GROUND])
    np.savetxt(path, data, delimiter=",", header="time,geo_found_z,geo_top_x", comments="", fmt="%.9g")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="railvib demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "bags" / "demo")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    print("railvib demo: simulating the passage (T2006, 30 km/h, 1 mm x 5 mm pulse joint) and the site ...", flush=True)
    rec = demo_record(out / "demo_recording.csv")
    drop = drop_test(out / "drop_test.csv", np.random.default_rng(7))
    from railvib.prediction.cli import mobility_main
    print("railvib demo: transfer mobility from the drop-weight test (railvib mobility):", flush=True)
    if mobility_main([str(drop), "--force-column", "force", "--out", str(out / "mobility.npz"),
                      "--plot", str(out / "mobility.png")]):
        return 1
    (out / "site.yaml").write_text("""site: demo_joint
description: demo site - a pulse joint in a ballasted tram track, a dwelling beside it
din4150_3_line: 2
defect: {id: joint_demo, type: pulse, height_mm: 1.0, length_mm: 5.0}
mobility_file: mobility.npz
receivers:
  - {sensor_id: geo_found, axis: z, location: foundation}
  - {sensor_id: geo_top, axis: x, location: top_floor}
""")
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
  - {{name: recorder, node: recorder, params: {{campaign: demo, bags_dir: {out}}}}}
  - {{name: daq1, node: sensor_driver, params: {{sensors_file: sensors.yaml}}}}
  - {{name: comparator, node: comparator, params: {{line: 2, location: foundation, area: residential,
     period: day, source: surface_tram, campaign: demo}}}}
  - {{name: simulator, node: simulator, params: {{vehicle: t2006, track: ballasted, speed_kmh: 30.0,
     site_file: site.yaml}}}}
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
    print(f"\nrailvib demo: {len(events)} messages received by the alarm subscriber ({alarms_path}):")
    for e in events:
        if e["topic"] == "/railvib/alarms":
            print(f"  {e['msg']['text']}")
        elif e["topic"] == "/railvib/forces":
            m = e["msg"]
            peaks = ", ".join(f"{w['peak_force'] / 1e3:.0f}" for w in m["wheelsets"])
            print(f"  FORCES {m['passage_id']}: {m['vehicle']} at {m['speed'] * 3.6:.0f} km/h over "
                  f"{m['defect']['type']} {m['defect']['height'] * 1e3:g} mm: wheelset peaks {peaks} kN "
                  f"(static {m['static_wheel_load'] / 1e3:.1f} kN)")
        else:
            m = e["msg"]
            fmt = lambda x: "-" if x is None else f"{x * 1e3:.2f}"  # noqa: E731
            peaks = ", ".join(f"{s['sensor_id']}/{s['axis']} PPV measured {fmt(s['measured_ppv'])} / predicted "
                              f"{fmt(s['predicted_ppv'])} mm/s" for s in m["sensors"])
            what = "predicted and measured" if any(x["predicted_ppv"] is not None for x in m["sensors"]) else "measured"
            print(f"  PASSAGE ({what}) {m['passage_id']}: {peaks}")
    bags = sorted((out / "demo").iterdir())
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
