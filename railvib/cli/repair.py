"""``railvib repair LINE``: rank a line's repairs by the exceedances and the KB_FTr they remove
(the core: railvib/prediction/repair.py)."""
from __future__ import annotations

import sys

from railvib.cli import Parser, number, output_dir, parse_args, positive_int
from railvib.config import ConfigError
from railvib.prediction.repair import (PERIODS, SimulationError, din4150_2, format_table, load_line, passage_rows,
                                       plan, rank_repairs, report, simulate_line, write_outputs)


def build_parser() -> Parser:
    ap = Parser(
        prog="railvib repair",
        description="Rank the repairs of a line's defects by the DIN 4150-3 exceedances per day they remove, then "
                    "by the DIN 4150-2 KB_FTr reduction (day, night) at each site's worst receiver. Every (site, "
                    "vehicle, speed) is simulated once as it is and once repaired, in parallel processes.")
    ap.add_argument("line", help="line file (config/lines/*.yaml)")
    ap.add_argument("--json", action="store_true", help='print {"repairs": [...], ...} as one JSON object')
    ap.add_argument("--out", type=output_dir, default=None, help="folder for repairs.csv, passages.csv and "
                    "repairs.md (created)")
    ap.add_argument("--workers", type=positive_int, default=None, help="processes [-] (default: one per core)")
    ap.add_argument("--samples", type=number(10, 5000, lo_open=False, integer=True), default=32,
                    help="Monte Carlo draws of each passage class's interval [-] (default 32: at 90 %% its extremes, "
                    "which hold a next draw with probability 31/33; every assumed vehicle and track value, the "
                    "Hertz constant and the mobility's random error drawn)")
    ap.add_argument("--confidence", type=number(0, 1, hi_open=True), default=0.9,
                    help="the interval's confidence [-] (default 0.9)")
    ap.add_argument("--no-interval", action="store_true", help="the central values only (32 times fewer passages)")
    return ap


def main(argv=None) -> int:
    from railvib.io import json_out
    import time
    args = parse_args(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        line = load_line(args.line)
    except (ValueError, ConfigError) as exc:
        print(f"railvib repair: {exc}", file=sys.stderr)
        return 2
    warnings = [f"site {ls.site.name}: {w}" for ls in line.sites for w in ls.site.prediction_mobility.band_warnings()]
    for w in warnings:
        print(f"railvib repair: warning: {w}", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        jobs = len(plan(line))
        results = simulate_line(line, workers=args.workers, progress=sys.stderr,
                                samples=0 if args.no_interval else args.samples, confidence=args.confidence)
    except SimulationError as exc:
        print(f"railvib repair: {exc}", file=sys.stderr)
        return 1
    elapsed = time.perf_counter() - t0
    rows = rank_repairs(line, results, args.confidence)
    if args.out:
        for p in write_outputs(rows, passage_rows(line, results), args.out):
            print(f"wrote {p}", file=sys.stderr)
    if args.json:
        print(json_out.dumps(report(line, rows, jobs, elapsed, warnings)))
        return 0
    lim = {p: din4150_2.limits(line.area, p, line.source) for p in PERIODS}
    print(f"{line.name} ({line.path}): {len(line.sites)} sites, {line.passages_per_day():g} passages/day "
          f"(day {sum(c.passages for c in line.traffic['day']):g}, night "
          f"{sum(c.passages for c in line.traffic['night']):g}); {jobs} passages simulated in {elapsed:.1f} s")
    print(f"DIN 4150-3 {line.duration.replace('_', '-')} at each site's building line; DIN 4150-2 "
          f"{line.area}, {line.source.replace('_', ' ')}: day A_u {lim['day'].a_u:g} A_r {lim['day'].a_r:g}, "
          f"night A_u {lim['night'].a_u:g} A_r {lim['night'].a_r:g}; every passage one 30 s cycle\n")
    print(format_table(rows))
    return 0

