"""The loop end to end, offline, on the simulated world: detection → speed and vehicle → forces →
prediction → comparison, and the defect inversion; passages per second and the errors.

    ./run python bench/loop.py [--seconds 330] [--seed 1] [--coverage-seconds 1500] [--samples 96]

The world (config/worlds/tram_line_seed.yaml: a T2006 line over a 1 mm step-up on both rails)
makes the record and two virtual drop-weight tests (one per rail; not timed); the loop is timed
(railvib.prediction.loop.compare_record, then railvib.prediction.inversion on the same passages).
Prints the figures and ends with one JSON line {"passages_per_s", "speed_error_pct_p95",
"inversion_error_pct", ...}. About 1 min for the default 330 s (8 passages) on 2 cores.

The coverage run (issue 22): a second world of ``--coverage-seconds`` whose every passage has its
own vehicle and track drawn from the provenance ranges (railvib.physics.draws; the predictor keeps
the shipped files), each passage predicted with its 90 % interval; ``interval_coverage`` is the
share of passages × receivers whose measured PPV lies inside (with ``interval_coverage_se``, its
binomial standard error; the receivers of one passage are not independent), and
``interval_median_ratio`` the median high/low. About 5 s per passage more.
"""
import argparse
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=330.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--coverage-seconds", type=float, default=1500.0,
                    help="world seconds of the interval's coverage run (0: none)")
    ap.add_argument("--samples", type=int, default=96, help="samples of each passage's interval")
    args = ap.parse_args()
    from railvib.io.tabular import read_csv
    from railvib.physics import Defect
    from railvib.cli.predict import mobility_main
    from railvib.prediction.inversion import ForwardModel, invert_height
    from railvib.prediction.observations import fit_receivers, observations_of_record
    from railvib.prediction.loop import compare_record, error_table
    from railvib.prediction.mobility import load_mobility
    from railvib.prediction.predict import RailMobilities
    from railvib.world import World, load_world, resolve_world_path, run_drop_test
    cfg = load_world(resolve_world_path("tram_line_seed"))
    tmp = tempfile.mkdtemp(prefix="railvib-loop-")
    w = World(cfg, seed=args.seed)
    path = os.path.join(tmp, "rec.csv")
    truth = w.write_record_csv(path, args.seconds)
    mobs = []
    for rail in ("near", "far"):
        res = run_drop_test(World(cfg, seed=args.seed), os.path.join(tmp, f"drop_{rail}.csv"), rail=rail)
        out = os.path.join(tmp, f"drop_{rail}.npz")
        mobility_main([str(res.path), "--force-column", "force", "--force-full-scale", f"{res.force_full_scale_n:g}",
                       "--out", out])
        mobs.append(load_mobility(out))
    mob = RailMobilities(*mobs)
    record = read_csv(path)
    t = time.perf_counter()
    # the site defect the predictor assumes: the type and a nominal 1 mm (the inversion below finds the height)
    loop = compare_record(record, mob, Defect(cfg.defect.kind, 1e-3), vehicles=["t2006", "am96"])
    t_loop = time.perf_counter() - t
    compared = [p for p in loop["passages"] if "receivers" in p]
    errs = []
    for p, tr in zip(compared, truth):
        errs.append(100 * abs(p["speed_kmh"] - tr["speed_kmh"]) / tr["speed_kmh"])
    t = time.perf_counter()
    obs, skipped = observations_of_record(record, fit_receivers(mobs), "t2006")
    est = invert_height(obs, mob, "step_up", ForwardModel(mob))
    t_inv = time.perf_counter() - t
    true_h = cfg.defect.height_m * 1e3
    inv_err = 100 * abs(est.height_m * 1e3 - true_h) / true_h
    print(f"world: {args.seconds:g} s, {len(truth)} passages (truth); loop found and compared {len(compared)}")
    print(f"loop (detection, speed, forces, prediction, comparison): {t_loop:.2f} s = "
          f"{len(compared) / t_loop:.2f} passages/s; stages {', '.join(f'{k} {v:.2f}' for k, v in loop['timing_s'].items())}")
    print(f"speed error: p50 {np.percentile(errs, 50):.2f} %, p95 {np.percentile(errs, 95):.2f} %, max {max(errs):.2f} %")
    print("PPV error predicted vs measured [dB] per receiver:")
    print("\n".join("  " + line for line in error_table(loop["error_stats"])))
    print(f"inversion from {est.passages} passages: {est.height_m * 1e3:.3f} mm ({est.low_m * 1e3:.3f}–"
          f"{est.high_m * 1e3:.3f}) vs {true_h:g} mm true: {inv_err:.1f} %, in {t_inv:.1f} s")
    green = green_run(cfg, args, mob)
    cov = coverage_run(cfg, args, mob) if args.coverage_seconds > 0 else {}
    print(json.dumps({**cov, **green, "passages_per_s": round(len(compared) / t_loop, 3),
                      "speed_error_pct_p95": round(float(np.percentile(errs, 95)), 3),
                      "inversion_error_pct": round(inv_err, 2), "passages": len(compared),
                      "inversion_s": round(t_inv, 2), "loop_s": round(t_loop, 2),
                      "ppv_error_db": {r: s["ppv"] for r, s in loop["error_stats"].items()}}))


def green_run(cfg, args, mob) -> dict:
    """The same world (seed, timetable, ground, instruments) with its wheel/rail forces from the moving
    Green's function on the analytic track (line.force_model: green, railvib.world.green_forces)
    instead of the predictor's own model: the loop's dB errors both ways."""
    import dataclasses
    from railvib.io.tabular import read_csv
    from railvib.physics import Defect
    from railvib.prediction.loop import compare_record, error_table
    from railvib.world import World
    tmp = tempfile.mkdtemp(prefix="railvib-green-")
    path = os.path.join(tmp, "rec.csv")
    t = time.perf_counter()
    World(dataclasses.replace(cfg, force_model="green"), seed=args.seed).write_record_csv(path, args.seconds)
    t_world = time.perf_counter() - t
    loop = compare_record(read_csv(path), mob, Defect(cfg.defect.kind, 1e-3), vehicles=["t2006", "am96"])
    print(f"the same world with its forces from the Green's function model (made in {t_world:.0f} s): "
          "PPV error predicted vs measured [dB] per receiver:")
    print("\n".join("  " + line for line in error_table(loop["error_stats"])))
    return {"ppv_error_db_green_forces": {r: s["ppv"] for r, s in loop["error_stats"].items()},
            "green_world_s": round(t_world, 1)}


def coverage_run(cfg, args, mob) -> dict:
    """The world with every passage's vehicle and track drawn from the provenance ranges
    (traffic.draw_model: not the shipped T2006 nor the shipped track), each passage predicted with
    its 90 % interval at its measured speed (the speed's uncertainty included), the measured PPV
    inside or not, per passage × receiver."""
    import dataclasses
    from railvib.io.tabular import read_csv
    from railvib.physics import Defect
    from railvib.prediction.loop import compare_record, interval_coverage
    from railvib.world import World
    drawn = dataclasses.replace(cfg, draw_model=True)
    tmp = tempfile.mkdtemp(prefix="railvib-coverage-")
    path = os.path.join(tmp, "rec.csv")
    t = time.perf_counter()
    truth = World(drawn, seed=args.seed + 100).write_record_csv(path, args.coverage_seconds)
    t_world = time.perf_counter() - t
    t = time.perf_counter()
    loop = compare_record(read_csv(path), mob, Defect(cfg.defect.kind, cfg.defect.height_m),
                          vehicles=["t2006", "am96"], interval_samples=args.samples)
    t_cov = time.perf_counter() - t
    passages = [p for p in loop["passages"] if "receivers" in p]
    c = interval_coverage(passages)
    by_rx = {}
    for p in passages:
        for r in p["receivers"]:
            by_rx.setdefault(r["receiver"], []).append(r["ppv_inside"])
    sources = {}
    for p in passages:
        for r in p["receivers"]:
            sources[r["largest_source"]] = sources.get(r["largest_source"], 0) + 1
    print(f"coverage run: {args.coverage_seconds:g} s of a world whose vehicles and track are drawn ({len(truth)} "
          f"passages, made in {t_world:.0f} s), {len(passages)} predicted with their 90 % interval in {t_cov:.0f} s")
    print(f"  measured PPV inside the interval: {c['coverage']:.3f} ± {c['standard_error']:.3f} (binomial s.e.) of "
          f"{c['n']} passages × receivers; median width high/low {c['median_ratio']:.2f}")
    for rx, v in by_rx.items():
        print(f"    {rx}: {sum(v)}/{len(v)}")
    print(f"  largest source: {sources}")
    return {"interval_coverage": round(c["coverage"], 4), "interval_coverage_se": round(c["standard_error"], 4),
            "interval_n": c["n"], "interval_median_ratio": round(c["median_ratio"], 3),
            "interval_coverage_by_receiver": {k: round(sum(v) / len(v), 3) for k, v in by_rx.items()},
            "interval_passages": len(passages), "interval_s": round(t_cov, 1)}


if __name__ == "__main__":
    main()
