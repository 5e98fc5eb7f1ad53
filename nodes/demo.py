"""``railvib demo``: the main job end to end, on the simulated world, in about two minutes.

The world (config/worlds/tram_line_seed.yaml, railvib/world) is a T2006 tram line over a joint the
demo does not tell railvib about; its ground, building, loads and noise are not railvib's model.

1. **Site survey**: a virtual drop-weight test at the joint on each rail (``railvib mobility``:
   rejected hits counted) gives the transfer mobilities; the site file assumes the joint is a 1.5 mm
   step-up (a guess from a visual inspection — the truth is for the world to know);
2. **Live campaign** (``railvib up``): a ``sensor_driver`` whose device is the world (``sim`` backend,
   real-time pace, geophones on a 24-bit ADC), the ``comparator`` (DIN 4150 alarms; passages with the
   speed and vehicle estimated from the axle impacts), the ``simulator`` (forces for each detected
   passage at its estimated speed and vehicle, the prediction at the receivers) and the ``recorder``
   (MCAP bag), while an alarm subscriber records /railvib/alarms, /railvib/passages and
   /railvib/forces as JSON lines; the speed estimates are shown beside the world's truth;
3. the bag (``railvib bag info``) and its offline analysis;
4. **After the campaign**: 330 s of the same world (8 trams) as a record: every passage predicted at
   its measured speed and compared with what was measured (dB errors per receiver), the defect
   inverted from the passages (``railvib invert``) beside the true one, the comparison repeated with
   the inverted defect, and the record analyzed with its figures. It needs only the world and the
   mobilities, so it is computed in a process of its own while the live campaign runs (which mostly
   waits for the world's real time), and shown after it.

The live campaign ends as soon as the world has ended and every tram's forces, compared passage and
the defect watch's estimate and the live intervals are in (at the latest after LIVE_S + 45 s).

Everything lands in ``bags/demo/``. No model of the site lives here: the world makes the data.
"""
from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import threading
import time

from railvib.cli import Parser


ROOT = pathlib.Path(__file__).resolve().parents[1]
WORLD = "tram_line_seed"
SEED = 1
LIVE_S = 50.0          # world time of the live part: two trams (at 8 s and 43 s)
CAMPAIGN_S = 330.0     # world time of the "recorded campaign" part: eight trams
ASSUMED_DEFECT = {"type": "step_up", "height_mm": 1.5}
DRIVER = "daq1"        # the live campaign's sensor driver
DEFECT_WATCH_PASSAGES = 2
#: the live prediction's interval: 48 draws a passage (about 5 s in the comparator's own process), enough for
#: its 90 % (Wilks: the 2nd smallest and largest, holding a next draw with probability 45/49)
INTERVAL_SAMPLES = 48


def site_survey(out: pathlib.Path, cfg) -> dict:
    """Drop tests on both rails → mobilities → site.yaml; returns {rail: mobility path}."""
    from railvib.cli.predict import mobility_main
    from railvib.world import World, run_drop_test
    mobs = {}
    for rail, side in (("near", "left"), ("far", "right")):
        res = run_drop_test(World(cfg, seed=SEED), out / f"drop_{rail}.csv", rail=rail)
        print(f"railvib demo: drop-weight test on the {rail} rail: {len(res.hits)} hits "
              f"({', '.join(h['kind'] for h in res.hits if h['kind'] != 'good') or 'all good'}); railvib mobility:",
              flush=True)
        if mobility_main([str(res.path), "--force-column", "force", "--force-full-scale",
                          f"{res.force_full_scale_n:g}", "--out", str(out / f"mobility_{rail}.npz")]
                         + (["--plot", str(out / "mobility.png")] if rail == "near" else [])):
            raise RuntimeError("railvib mobility failed")
        mobs[side] = out / f"mobility_{rail}.npz"
    receivers = "\n".join(
        f"  - {{sensor_id: {r['id']}, axis: {a}, location: {din4150_3_location(r['location'])}}}"
        for r in cfg_receivers(cfg) for a in r["axes"])
    (out / "site.yaml").write_text(f"""site: demo_joint
description: the world's joint as surveyed - drop tests on both rails; the defect ASSUMED (not measured)
din4150_3_line: 2
defect: {{id: joint_demo, type: {ASSUMED_DEFECT['type']}, height_mm: {ASSUMED_DEFECT['height_mm']}}}
mobility_files: {{left: {mobs['left'].name}, right: {mobs['right'].name}}}
receivers:
{receivers}
""")
    return mobs


def cfg_receivers(cfg) -> list:
    return [{"id": r.id, "location": r.location, "axes": list(r.axes)} for r in cfg.receivers]


def din4150_3_location(world_location: str) -> str:
    """The DIN 4150-3 location a world receiver is judged at: its own (top_floor, floor_slab), else the
    foundation (a sensor on the ground beside the building stands for its foundation)."""
    return world_location if world_location in ("top_floor", "floor_slab") else "foundation"


def live_campaign(out: pathlib.Path, env) -> tuple[int, list]:
    """railvib up over the world for LIVE_S; returns (exit code, the subscriber's messages)."""
    sensors = (ROOT / "config" / "sensors" / "world_tram_line.yaml").read_text()
    world_path = ROOT / "config" / "worlds" / f"{WORLD}.yaml"
    sensors = sensors.replace("backend: {type: sim, world: config/worlds/tram_line_seed.yaml, seed: 1, pace: realtime}",
                              f"backend: {{type: sim, world: {world_path}, seed: {SEED}, pace: realtime, "
                              f"duration_s: {LIVE_S:g}, epoch_s: {time.time():.3f}, "
                              f"truth_path: {out / 'live_truth.jsonl'}}}")
    if "truth_path" not in sensors:
        raise RuntimeError("config/sensors/world_tram_line.yaml: its backend line changed; update nodes/demo.py")
    (out / "sensors.yaml").write_text(sensors)
    (out / "campaign.yaml").write_text(f"""campaign: demo
description: railvib demo - live monitoring and prediction on the simulated world
nodes:
  - {{name: recorder, node: recorder, params: {{campaign: demo, bags_dir: {out}}}}}
  - {{name: {DRIVER}, node: sensor_driver, params: {{sensors_file: sensors.yaml}}}}
  - {{name: comparator, node: comparator, params: {{line: 2, location: foundation, area: residential,
     period: day, source: surface_tram, campaign: demo, site_file: site.yaml, interval_samples: {INTERVAL_SAMPLES},
     defect_watch_passages: {DEFECT_WATCH_PASSAGES}, defect_state_path: {out / 'defect_estimates.jsonl'}}}}}
  - {{name: simulator, node: simulator, params: {{vehicle: t2006, track: ballasted, speed_kmh: 30.0,
     defect_type: step_up, defect_height_mm: {ASSUMED_DEFECT['height_mm']}}}}}
""")
    alarms_path = out / "alarms.jsonl"
    print(f"\nrailvib demo: live campaign {out / 'campaign.yaml'} on the world ({LIVE_S:g} s, real time) ...",
          flush=True)
    with open(alarms_path, "w") as fh:
        sub = subprocess.Popen([sys.executable, "-m", "nodes.echo", "/railvib/alarms", "/railvib/passages",
                                "/railvib/forces"], stdout=fh, cwd=ROOT, env=env)
        up = subprocess.Popen([sys.executable, "-m", "railvib.cli", "up", str(out / "campaign.yaml"),
                               "--duration", f"{LIVE_S + 45:g}"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                              text=True)
        driver_done = threading.Event()

        def relay():
            for line in up.stdout:
                sys.stdout.write(line)
                sys.stdout.flush()
                if line.startswith(f"railvib up: {DRIVER} finished"):
                    driver_done.set()
                    print("railvib demo: the world's run is over: from now on the driver and the comparator "
                          "report its sensors silent (ERROR), as they would a sensor that stops, while the "
                          "last passages are compared", flush=True)
        relay_thread = threading.Thread(target=relay, daemon=True)
        relay_thread.start()
        # up stops by itself after LIVE_S + 45 s; once the world has ended and every tram's forces, its
        # compared passage and the defect watch's estimate are in, it is stopped at once (Ctrl-C)
        while up.poll() is None:
            if driver_done.is_set() and live_work_done(alarms_path, out):
                time.sleep(1.0)      # the recorder writes the last messages it got
                print("railvib demo: the live part's passages, forces and defect estimate are in; stopping "
                      "railvib up", flush=True)
                up.send_signal(signal.SIGINT)
                break
            time.sleep(0.2)
        up.wait()
        relay_thread.join(10)
        time.sleep(1.0)
        sub.terminate()
        sub.wait(10)
    events = [json.loads(x) for x in alarms_path.read_text().splitlines() if x.strip()]
    return up.returncode, events


def live_work_done(alarms_path: pathlib.Path, out: pathlib.Path) -> bool:
    """Whether every passage of the world's truth (complete once the driver finished) has its
    /railvib/forces and, after them, its compared /railvib/passages message with the prediction's
    interval, and the defect watch
    (every DEFECT_WATCH_PASSAGES) has written its estimates."""
    truth_path = out / "live_truth.jsonl"
    try:
        truth = [json.loads(x) for x in truth_path.read_text().splitlines() if x.strip()]
        lines = alarms_path.read_text().splitlines()
        estimates = (out / "defect_estimates.jsonl").read_text().splitlines() if \
            (out / "defect_estimates.jsonl").exists() else []
    except (OSError, ValueError):
        return False
    n = sum(t.get("kind") == "passage" for t in truth)
    forced, compared = set(), set()
    for x in lines:
        try:
            e = json.loads(x)
        except ValueError:          # the line being written
            continue
        pid = e.get("msg", {}).get("passage_id")
        if e.get("topic") == "/railvib/forces":
            forced.add(pid)
        elif e.get("topic") == "/railvib/passages" and pid in forced and any(
                s.get("interval_confidence") is not None for s in e["msg"].get("sensors", [])):
            compared.add(pid)            # predicted with its interval
    return n > 0 and len(compared) >= n and len([x for x in estimates if x.strip()]) >= n // DEFECT_WATCH_PASSAGES


def _mm(x):
    return "-" if x is None else f"{x * 1e3:.2f}"


def show_live(events, truth_path: pathlib.Path):
    truth = [json.loads(x) for x in truth_path.read_text().splitlines() if x.strip()] if truth_path.exists() else []
    truth = [t for t in truth if t.get("kind") == "passage"]
    print(f"\nrailvib demo: {len(events)} messages received by the alarm subscriber:")
    for e in events:
        m = e["msg"]
        if e["topic"] == "/railvib/alarms":
            print(f"  {m['text']}")
        elif e["topic"] == "/railvib/forces":
            peaks = ", ".join(f"{w['peak_force'] / 1e3:.0f}" for w in m["wheelsets"])
            print(f"  FORCES {m['passage_id']}: {m['vehicle']} at {m['speed'] * 3.6:.1f} km/h over "
                  f"{m['defect']['type']} {m['defect']['height'] * 1e3:g} mm: wheelset peaks {peaks} kN")
        else:
            rows = "; ".join(f"{s['sensor_id']}/{s['axis']} {_mm(s['measured_ppv'])} measured / "
                             f"{_mm(s['predicted_ppv'])} predicted"
                             + ("" if s.get("interval_confidence") is None else
                                f" ({s['interval_confidence'] * 100:.0f} %: {_mm(s['predicted_ppv_low'])}–"
                                f"{_mm(s['predicted_ppv_high'])}, mostly {s['interval_largest_source']})")
                             + ("" if s.get("ppv_error_db") is None else f" ({s['ppv_error_db']:+.1f} dB)")
                             for s in m["sensors"])
            speed = "?" if m.get("speed") is None else f"{m['speed'] * 3.6:.1f}"
            print(f"  PASSAGE {m['passage_id']}: {m['vehicle'] or '?'} at {speed} km/h "
                  f"({m.get('speed_method') or m.get('speed_source')}); PPV mm/s {rows}")
    passages = {}
    for e in events:
        if e["topic"] == "/railvib/passages":
            passages[e["msg"]["passage_id"]] = e["msg"]
    if truth:
        print("\nrailvib demo: speed from the axle impacts beside the world's truth:")
        for p, t in zip(sorted(passages.values(), key=lambda m: m["start"]["sec"] + m["start"]["nanosec"] * 1e-9), truth):
            if p.get("speed") is None:
                print(f"  {p['passage_id']}: no speed estimated, {t['speed_kmh']:.2f} km/h true")
                continue
            est = p["speed"] * 3.6
            print(f"  {p['passage_id']}: {p['vehicle'] or '?'} {est:.2f} km/h estimated, {t['speed_kmh']:.2f} km/h "
                  f"true ({100 * (est - t['speed_kmh']) / t['speed_kmh']:+.2f} %), payload {t['payload_kg'] / 1e3:.1f} t")
    return truth


def campaign_after(out: pathlib.Path, cfg, mobs) -> dict:
    """The world's 330 s as a record: compare, invert, compare again; returns the figures."""
    from railvib.io.tabular import read_csv
    from railvib.physics import Defect
    from railvib.cli.invert import main as invert
    from railvib.prediction.loop import compare_record, error_table
    from railvib.prediction.mobility import load_mobility
    from railvib.prediction.predict import RailMobilities
    from railvib.world import World
    w = World(cfg, seed=SEED)
    print(f"\nrailvib demo: after the campaign: {CAMPAIGN_S:g} s of the world as a record ...", flush=True)
    rec_path = out / "campaign_record.csv"
    truth = w.write_record_csv(rec_path, CAMPAIGN_S)
    mob = RailMobilities(load_mobility(mobs["left"]), load_mobility(mobs["right"]))
    record = read_csv(rec_path)
    assumed = Defect(ASSUMED_DEFECT["type"], ASSUMED_DEFECT["height_mm"] * 1e-3)
    first = compare_record(record, mob, assumed, vehicles=["t2006", "am96"])
    print(f"railvib demo: predicted with the ASSUMED defect ({ASSUMED_DEFECT['type']} {ASSUMED_DEFECT['height_mm']} mm) "
          "vs measured, PPV error [dB] per receiver:")
    print("\n".join("  " + x for x in error_table(first["error_stats"])))
    print("\nrailvib demo: the defect from the passages (railvib invert):", flush=True)
    inv_json = out / "invert.json"
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = invert([str(rec_path), "--mobility", f"{mobs['left']},{mobs['right']}", "--vehicle", "t2006",
                       "--defect-type", ASSUMED_DEFECT["type"], "--json"])
    if code:
        raise RuntimeError("railvib invert failed")
    inv = json.loads(buf.getvalue().strip().splitlines()[-1])
    inv_json.write_text(json.dumps(inv, indent=1))
    d, true = inv["defect"], cfg.defect
    print(f"  inferred: {d['type']} {d['height_mm']:.2f} mm (95 % interval {d['height_mm_low']} to "
          f"{d['height_mm_high']} mm) from {inv['passages']} passages")
    print(f"  true:     {true.kind} {true.height_m * 1e3:.2f} mm on {true.rails} rails (the world's file)")
    second = compare_record(record, mob, Defect(d["type"], d["height_mm"] * 1e-3), vehicles=["t2006", "am96"])
    print("\nrailvib demo: predicted with the INFERRED defect vs measured, PPV error [dB] per receiver:")
    print("\n".join("  " + x for x in error_table(second["error_stats"])))
    speeds = [(p["speed_kmh"], t["speed_kmh"]) for p, t in zip([p for p in second["passages"] if "receivers" in p], truth)]
    errs = [100 * abs(a - b) / b for a, b in speeds]
    print(f"\nrailvib demo: speed errors over the {len(errs)} passages: max {max(errs):.2f} %")
    (out / "comparison.json").write_text(json.dumps({"assumed": first, "inferred": second}, indent=1, default=str))
    return {"record": rec_path, "invert": inv, "truth": truth, "speed_errors_pct": errs}


def main(argv=None) -> int:
    from railvib.world import load_world, resolve_world_path
    ap = Parser(prog="railvib demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "bags" / "demo",
                    help="the folder for the demo's bags, records and tables (default: bags/demo)")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_world(resolve_world_path(WORLD))
    print(f"railvib demo: the world {WORLD} (config/worlds/{WORLD}.yaml, seed {SEED}): its defect, ground and "
          "loads are not told to railvib", flush=True)
    site_survey(out, cfg)
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # a domain of its own (unless ROS_DOMAIN_ID says otherwise), so a running campaign is not disturbed
    env.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
    print(f"railvib demo: ROS domain {env['ROS_DOMAIN_ID']}, discovery {env['ROS_AUTOMATIC_DISCOVERY_RANGE']} "
          "(set ROS_DOMAIN_ID to choose; `ROS_DOMAIN_ID=N railvib echo /railvib/alarms` to listen in)", flush=True)
    # the after-campaign part needs only the world and the mobilities: it runs beside the live
    # campaign (which mostly waits for the world's real time), its output shown after the live part's
    after = start_after_part(out)
    try:
        code, events = live_campaign(out, env)
    except BaseException:
        after.kill()
        after.wait()
        raise
    if code != 0:
        after.kill()
        after.wait()
        print(f"railvib demo: railvib up failed with exit code {code}", file=sys.stderr)
        return code
    show_live(events, out / "live_truth.jsonl")
    bags = sorted((out / "demo").iterdir()) if (out / "demo").is_dir() else []
    if bags:
        print(f"\nrailvib demo: the campaign's bag ({bags[-1]}):")
        from railvib.cli.bag import main as bag
        bag(["info", str(bags[-1])])
        print("\nrailvib demo: the bag analyzed offline (the live comparator's core, no DDS)")
        from railvib.cli.analyze import main as analyze
        analyze([str(bags[-1])])
    return finish_after_part(after)


def after_part(out: pathlib.Path) -> int:
    """After the campaign: the world's record compared, inverted, compared again and analyzed with
    its figures (prints as it goes); returns analyze's exit code."""
    from railvib.world import load_world, resolve_world_path
    cfg = load_world(resolve_world_path(WORLD))
    mobs = {"left": out / "mobility_near.npz", "right": out / "mobility_far.npz"}
    after = campaign_after(out, cfg, mobs)
    where = {r["id"]: din4150_3_location(r["location"]) for r in cfg_receivers(cfg)}
    print("\nrailvib demo: the campaign record analyzed (DIN 4150-2 with one cycle per passage, 12 trams/h); "
          "DIN 4150-3 judges each sensor at its location in the world: "
          + ", ".join(f"{sid} {loc}" for sid, loc in sorted(where.items()))
          + " (a sensor on the ground stands for the foundation; at the top floor only the horizontal axes)")
    from railvib.cli.analyze import main as analyze
    code = analyze([str(after["record"]), "--cycles", "passage", "--trains-per-hour", "12",
                    "--locations", ",".join(f"{sid}={loc}" for sid, loc in sorted(where.items())),
                    "--plot", str(out / "analysis.png")])
    print(f"\nrailvib demo: figures in {out / 'analysis.png'}, {out / 'mobility.png'}")
    return code


def start_after_part(out: pathlib.Path) -> subprocess.Popen:
    """after_part(out) in a process of its own, its stdout and stderr kept in temporary files."""
    files = (tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+"))
    proc = subprocess.Popen([sys.executable, "-c", "import sys, pathlib, nodes.demo as d; "
                             "sys.exit(d.after_part(pathlib.Path(sys.argv[1])))", str(out)],
                            cwd=ROOT, stdout=files[0], stderr=files[1], text=True)
    proc.files = files
    return proc


def finish_after_part(proc: subprocess.Popen) -> int:
    """Wait for the after-campaign process, show what it printed; its exit code."""
    code = proc.wait()
    sys.stdout.flush()
    for f, stream in zip(proc.files, (sys.stdout, sys.stderr)):
        f.seek(0)
        stream.write(f.read())
        stream.flush()
        f.close()
    return code

if __name__ == "__main__":
    sys.exit(main())
