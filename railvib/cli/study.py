"""``railvib study``: PPV, VdB and KB_Fmax of the hybrid prediction over speeds x defect sizes x
receivers (the core: railvib/prediction/study.py)."""
from __future__ import annotations

import math
import os
import sys

from railvib.cli import Parser, number, output_dir, parse_args, positive_float, positive_int
from railvib.prediction.study import DEFAULT_SITE, INTERVAL_KEYS, Case, _load_mobility, parse_grid, pivot, run_study, write_outputs


def build_parser() -> Parser:
    from railvib.physics.defects import DEFECT_TYPES
    ap = Parser(
        prog="railvib study",
        description="PPV, VdB and KB_Fmax of the hybrid prediction over a grid of speeds and defect sizes, at every "
                    "receiver of a site (seed 001 table 1 and fig. 8). Each (speed, height) is simulated once, in "
                    "parallel processes, and convolved with every receiver's mobility.")
    ap.add_argument("--vehicle", default="t2006", help="vehicle in config/vehicles or a YAML path (default t2006)")
    ap.add_argument("--track", default="ballasted", help="track in config/tracks or a YAML path (default ballasted)")
    ap.add_argument("--defect", default="step_up", choices=[d for d in DEFECT_TYPES if d != "none"],
                    help="defect type (default step_up, as seed 001 table 1)")
    ap.add_argument("--speeds", default="20:80:10", help="speeds [km/h]: start:stop:step (stop included) or a comma "
                    "list (default 20:80:10)")
    ap.add_argument("--heights", default="1", help="defect heights [mm], comma list or start:stop:step (default 1)")
    ap.add_argument("--length-mm", type=positive_float, default=5.0, help="defect length [mm] for ramp/pulse types (default 5)")
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--site", default=None, help="site YAML (config/sites/NAME.yaml or a path), several "
                     "comma-separated, or a folder of site YAMLs: the forces of each passage are shared by every "
                     f"site; default {DEFAULT_SITE} (synthetic, seed-001-like)")
    src.add_argument("--mobility", default=None, help="a mobility file from railvib mobility (.npz) instead of a site")
    ap.add_argument("--workers", type=positive_int, default=None, help="processes [-] (default: one per core)")
    dask = ap.add_mutually_exclusive_group()
    dask.add_argument("--scheduler", default=None, help="run every passage as a task on the Dask cluster at "
                      "tcp://HOST:PORT (its workers need the same railvib and config)")
    dask.add_argument("--dask", action="store_true", help="on a Dask cluster of this machine's cores "
                      "(dask.distributed.LocalCluster)")
    ap.add_argument("--samples", type=number(10, 5000, lo_open=False, integer=True), default=96,
                    help="Monte Carlo samples of each passage's interval [-] (default 96; every assumed vehicle and track "
                    "value, the Hertz constant and the mobility's random error drawn)")
    ap.add_argument("--confidence", type=number(0, 1, hi_open=True), default=0.9, help="the interval's confidence [-] "
                    "(default 0.9)")
    ap.add_argument("--no-interval", action="store_true", help="the nominal values only (96 times fewer passages)")
    ap.add_argument("--json", action="store_true", help='print {"rows": [...]} as one JSON object')
    ap.add_argument("--out", type=output_dir, default=None, help="folder for study.csv, table.csv and study.png "
                    "(created)")
    return ap


def main(argv=None) -> int:
    from railvib.io import json_out
    import time
    from railvib.config import ConfigError, load_yaml  # noqa: F401
    args = parse_args(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        speeds = parse_grid(args.speeds, "--speeds")
        heights = parse_grid(args.heights, "--heights")
        if not (math.isfinite(args.length_mm) and args.length_mm > 0):
            raise ValueError(f"--length-mm must be > 0, got {args.length_mm!r}")
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        from railvib.physics import Defect, load_vehicle
        from railvib.physics.passage import MAX_SPEED_M_S
        from railvib.physics.track import load_track
        load_vehicle(args.vehicle)
        load_track(args.track)
        for s in speeds:
            if s / 3.6 > MAX_SPEED_M_S:
                raise ValueError(f"--speeds: {s:g} km/h is above the model's {MAX_SPEED_M_S * 3.6:g} km/h")
        for h in heights:
            Defect(args.defect, h * 1e-3, args.length_mm * 1e-3)  # validates the height
        mob, source = _load_mobility(args)
        if args.scheduler is not None:
            from railvib.archive import check_scheduler
            check_scheduler(args.scheduler)
    except (ValueError, ConfigError) as exc:
        print(f"railvib study: {exc}", file=sys.stderr)
        return 2
    sites = mob if isinstance(mob, dict) else {None: mob}
    for name, m in sites.items():
        for w in m.band_warnings():
            print(f"railvib study: warning: {name + ': ' if name else ''}{w}", file=sys.stderr)
    cases = [Case(args.vehicle, args.track, args.defect, h * 1e-3, args.length_mm * 1e-3, s / 3.6)
             for h in heights for s in speeds]
    t0 = time.perf_counter()
    cluster = None
    try:
        scheduler = args.scheduler
        if args.dask:
            from dask.distributed import Client, LocalCluster
            cluster = LocalCluster(n_workers=args.workers or os.cpu_count() or 1, threads_per_worker=1)
            scheduler = Client(cluster)
        rows = run_study(cases, mob, workers=args.workers, progress=sys.stderr, scheduler=scheduler,
                         samples=0 if args.no_interval else args.samples, confidence=args.confidence)
    except ValueError as exc:  # --scheduler: no cluster there
        print(f"railvib study: {exc}", file=sys.stderr)
        return 2
    finally:
        if cluster is not None:
            scheduler.close()
            cluster.close()
    elapsed = time.perf_counter() - t0
    title = (f"{args.vehicle} on {args.track} track, {args.defect}, {source}: {len(cases)} passages in "
             f"{elapsed:.1f} s")
    if args.out:
        import pathlib
        for name in sites:  # several sites: one folder each
            site_rows = [r for r in rows if r.get("site") == name]
            out = pathlib.Path(args.out) / name if name else args.out
            for p in write_outputs(site_rows, out, title if not name else f"{name}: {title}"):
                print(f"wrote {p}", file=sys.stderr)
    if args.json:
        keep = (("site",) if None not in sites else ()) + (
            "speed_kmh", "height_mm", "receiver", "ppv_mm_s", "vdb", "kb_fmax", "dominant_frequency_hz")
        keep += tuple(k for k in INTERVAL_KEYS if rows and k in rows[0])
        print(json_out.dumps({"rows": [{k: r[k] for k in keep} for r in rows],
                          "interval": None if args.no_interval else {"confidence": args.confidence,
                                                                      "samples": args.samples},
                          "defect_type": args.defect, "vehicle": args.vehicle, "track": args.track,
                          "source": source, "elapsed_s": round(elapsed, 3)}))
    else:
        print(title)
        for name in sites:
            site_rows = [r for r in rows if r.get("site") == name]
            receivers = list(dict.fromkeys(r["receiver"] for r in site_rows))
            width = max(len(n) for n in receivers)
            for h in heights:
                tab = pivot(site_rows, "ppv_mm_s", height_mm=round(h, 6))
                print(f"\n{name + ': ' if name else ''}PPV [mm/s], {args.defect} {h:g} mm")
                col = 8 if args.no_interval else 13
                print(" " * width + "  " + "".join(f"{s:>{col}g}" for s in speeds) + "  km/h")
                for n in receivers:
                    print(n.ljust(width) + "  " + "".join(f"{tab[n][round(s, 6)]:{col}.3f}" for s in speeds))
                    if not args.no_interval:
                        lo = pivot(site_rows, "ppv_mm_s_low", height_mm=round(h, 6))[n]
                        hi = pivot(site_rows, "ppv_mm_s_high", height_mm=round(h, 6))[n]
                        print(f"{args.confidence * 100:.0f} %".rjust(width) + "  "
                              + "".join(f"{lo[round(s, 6)]:.3g}–{hi[round(s, 6)]:.3g}".rjust(col) for s in speeds))
    return 0

