"""``railvib invert``: the defect that explains the passages of a recording.

    railvib invert REC.csv --mobility M.npz[,M_OTHER_RAIL.npz] --vehicle t2006 --defect-type step_up|auto
        [--rails 2|1] [--track ballasted] [--json]

REC.csv: time [s] and one velocity column [m/s] per receiver, named like the mobility's receivers
(the drop-weight CSV's column names, e.g. ``foundation/z``). Each passage is found and timed by the
comparator's core, its speed and vehicle from its axle-impact train (railvib.monitoring.axle_speed);
passages without a measured speed (method ``nominal``) or of another vehicle are left out and
listed. Two mobility files (a drop test on each rail) put each rail's force through its own
mobility. ``--json`` prints ``{"defect": {"type", "height_mm", "height_mm_low", "height_mm_high",
"open_low", "open_high", "rms_residual_db"}, "passages": N, ...}``; an open end of the interval is
``null``. Exit code 2 on bad input, naming the option or the channel.
"""
from __future__ import annotations

import pathlib
import sys

from railvib.io import json_out
from railvib.cli import Parser, parse_args
from railvib.prediction.observations import fit_receivers, observations_of_record


def build_parser() -> Parser:
    ap = Parser(prog="railvib invert", description="Defect height (or type) that explains the "
                                 "measured PPVs of the passages in a recording, through the hybrid prediction.")
    ap.add_argument("record", type=pathlib.Path, help="CSV: time [s], one velocity column [m/s] per receiver")
    ap.add_argument("--mobility", required=True, help="mobility file(s) from railvib mobility: one, or two "
                    "comma-separated (a drop test on each rail: left,right)")
    ap.add_argument("--vehicle", default="t2006", help="the vehicle whose passages are used (default t2006); "
                    "'any': every identified vehicle")
    ap.add_argument("--defect-type", default="step_up", help="step_up | step_down | pulse | ramp | auto (the type "
                    "that fits best)")
    ap.add_argument("--rails", type=int, default=2, choices=[1, 2],
                    help="rails carrying the defect [-]: 2 (default) or 1 (the two-rail model, ~3x slower)")
    ap.add_argument("--track", default="ballasted", help="track in config/tracks (default ballasted)")
    ap.add_argument("--receivers", default=None, help="comma-separated receivers to fit (default: those whose "
                    "trusted mobility band covers 10–80 Hz, the band the vehicle modes and impacts need)")
    ap.add_argument("--unit", default="m/s", choices=["m/s", "mm/s"], help="unit of the record's columns")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    return ap


def main(argv=None) -> int:
    from railvib.io.tabular import RecordError, read_csv
    from railvib.prediction.inversion import ForwardModel, invert_height, invert_type
    from railvib.prediction.mobility import load_mobility
    from railvib.prediction.predict import RailMobilities
    from railvib.config import ConfigError
    from railvib.monitoring.axle_speed import load_layout
    from railvib.physics.track import load_track
    args = parse_args(build_parser(), argv)
    if isinstance(args, int):
        return args
    types = ("step_up", "step_down", "pulse", "ramp")
    try:
        if args.defect_type != "auto" and args.defect_type not in types:
            raise ValueError(f"--defect-type {args.defect_type!r}: expected one of {', '.join(types)} or auto")
        for option, value, load in (("--vehicle", args.vehicle, load_layout), ("--track", args.track, load_track)):
            try:
                if value != "any":
                    load(value)
            except ConfigError as exc:
                raise ValueError(f"{option} {value}: {exc}") from None
        files = [f for f in args.mobility.split(",") if f]
        if len(files) not in (1, 2):
            raise ValueError(f"--mobility: expected one file or two comma-separated, got {args.mobility!r}")
        mobs = [load_mobility(f) for f in files]
        mob = mobs[0] if len(mobs) == 1 else RailMobilities(*mobs)
        record = read_csv(args.record)
        if args.unit == "mm/s":
            record.v_m_s = record.v_m_s * 1e-3
        missing = [r for r in mob.receivers if r not in record.channels]
        if len(missing) == len(mob.receivers):
            raise ValueError(f"{args.record}: no channel named like a receiver of the mobility "
                             f"({', '.join(mob.receivers)}); the record's channels are {', '.join(record.channels)}")
        if args.receivers:
            use = [r for r in args.receivers.split(",") if r]
            bad = [r for r in use if r not in mob.receivers or r not in record.channels]
            if bad:
                raise ValueError(f"--receivers: {', '.join(bad)} not both a receiver of the mobility "
                                 f"({', '.join(mob.receivers)}) and a channel of {args.record}")
        else:
            use = [r for r in fit_receivers(mobs) if r in record.channels]
            if not use:
                raise ValueError("no receiver's trusted mobility band covers 10–80 Hz: name them with --receivers")
        obs, skipped = observations_of_record(record, use, args.vehicle)
        if not obs:
            raise ValueError(f"{args.record}: no passage with a measured speed of vehicle {args.vehicle!r} "
                             f"({len(skipped)} passages left out: "
                             f"{'; '.join(s['reason'] for s in skipped[:3]) or 'none detected'})")
        model = ForwardModel(mob, track=args.track, rails="both" if args.rails == 2 else "left")
        if args.defect_type == "auto":
            est, by_type, ambiguous = invert_type(obs, mob, types, model)
        else:
            est, by_type, ambiguous = invert_height(obs, mob, args.defect_type, model), {}, []
    except (RecordError, ValueError, OSError) as exc:   # ConfigError is a ValueError
        print(f"railvib invert: {exc}", file=sys.stderr)
        return 2
    out = {"defect": est.as_dict(), "passages": est.passages,
           "per_passage": [{"start_s": o.start_s, "speed_kmh": o.speed_m_s * 3.6, "vehicle": o.vehicle,
                            "height_mm": h * 1e3} for o, h in zip(obs, est.per_passage_m)],
           "skipped": skipped, "rails": args.rails, "mobility": files, "receivers": use,
           "missing_receivers": missing}
    if by_type:
        out["types"] = {t: e.as_dict() for t, e in by_type.items()}
        out["ambiguous_with"] = ambiguous
    if args.json:
        print(json_out.dumps(out))
        return 0
    d = out["defect"]
    lo = "open" if d["height_mm_low"] is None else f"{d['height_mm_low']:.2f}"
    hi = "open" if d["height_mm_high"] is None else f"{d['height_mm_high']:.2f}"
    print(f"receivers fitted: {', '.join(use)}")
    print(f"{d['type']}: {d['height_mm']:.2f} mm (95 % interval {lo} to {hi} mm) from {est.passages} passages; "
          f"rms misfit {d['rms_residual_db']:.1f} dB")
    for p in out["per_passage"]:
        print(f"  passage at {p['start_s']:.1f} s, {p['vehicle']} at {p['speed_kmh']:.1f} km/h: {p['height_mm']:.2f} mm")
    for s in skipped:
        print(f"  left out: passage at {s['start_s']:.1f} s: {s['reason']}")
    if ambiguous:
        print(f"  the PPVs fit {', '.join(ambiguous)} about as well: the type is not determined by them")
    for r in missing:
        print(f"  warning: receiver {r} of the mobility is not in the record")
    return 0

