"""``python -m railvib.world``: run a world without ROS.

    python -m railvib.world run WORLD [--seed 1] [--seconds 120] [--truth T.jsonl] [--csv V.csv]
        simulate as fast as possible; print the ground truth as JSON lines (passages: vehicle, payload,
        speed, true PPV per channel); --csv: the calibrated record (time, <receiver>/<axis> in m/s,
        geophone response not corrected) that ``railvib analyze`` reads
    python -m railvib.world droptest WORLD --out DROP.csv [--seed 1] [--rail near|far]
        the virtual drop-weight test: DROP.csv for ``railvib mobility`` and DROP.truth.json

Exit code 2 on a bad world file (the message names the file and the field).
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from railvib.config import ConfigError


def main(argv=None) -> int:
    from railvib.world import World, load_world, resolve_world_path, run_drop_test
    ap = argparse.ArgumentParser(prog="python -m railvib.world")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="simulate and print the ground truth")
    r.add_argument("world")
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--seconds", type=float, default=120.0)
    r.add_argument("--truth", help="also write the truth as JSON lines here")
    r.add_argument("--csv", help="write the calibrated record here")
    d = sub.add_parser("droptest", help="virtual drop-weight test at the defect")
    d.add_argument("world")
    d.add_argument("--out", required=True)
    d.add_argument("--seed", type=int, default=1)
    d.add_argument("--rail", choices=["near", "far"], help="the rail hit (default: the world file's)")
    args = ap.parse_args(argv)
    try:
        cfg = load_world(resolve_world_path(args.world))
    except ConfigError as exc:
        print(f"python -m railvib.world: {exc}", file=sys.stderr)
        return 2
    w = World(cfg, seed=args.seed, truth_path=getattr(args, "truth", None))
    if args.cmd == "droptest":
        res = run_drop_test(w, args.out, rail=args.rail)
        bad = [f"{h['kind']} at {h['time_s']:.2f} s" for h in res.hits if h["kind"] != "good"]
        print(f"{res.path}: {len(res.hits)} hits ({', '.join(bad) or 'all good'}), {res.fs_hz:g} Hz, "
              f"columns force + {', '.join(res.columns)}; truth in {res.truth_path}")
        print(f"next: ./run railvib mobility {res.path} --force-column force --force-full-scale {res.force_full_scale_n:g} "
              f"--out {res.path.with_suffix('.npz')}")
        return 0
    if args.csv:
        w.write_record_csv(args.csv, args.seconds)
        for rec in w.truth:
            print(json.dumps(rec))
        return 0
    n = int(round(args.seconds * w.fs_hz))
    printed, step = 0, int(w.fs_hz * 10)
    for i0 in range(0, n, step):
        w.read(min(step, n - i0))
        for rec in w.truth[printed:]:
            print(json.dumps(rec))
        printed = len(w.truth)
    return 0


if __name__ == "__main__":
    sys.exit(main())
