"""``railvib mobility DROPTEST.csv`` and ``railvib predict``: the experimental half of the hybrid method.

    railvib mobility DROP.csv --force-column force [--unit mm/s] [--window-s 2] --out M.npz [--plot M.png]
        DROP.csv: time [s], the impact force [N], and one velocity column per receiver
        (named <sensor>/<axis> or any name); prints the coherent band of every receiver.
    railvib predict --forces F.csv --mobility M.npz [--sample-rate-hz R] [--json] [--out V.csv] [--plot V.png]
        F.csv: the output of railvib simulate --out (time_s, one column per wheelset in N, their
        static loads and contacts per row; an older CSV without them: static load from the first
        sample, 2 contacts per row, with a warning); the pipeline of the simulator node
        (railvib.prediction.predict.predict_passage, optionally resampled to R first); prints
        predicted PPV, dominant frequency and KB_Fmax per receiver (DIN 4150-3 line 2 foundation
        limit unless --line/--location say otherwise). --out V.csv: every value exact.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

from railvib.io.tabular import RecordError, read_csv


def _read_table(path):
    """(column names without time, values [n_columns, n], fs) of a CSV with a time column, unscaled."""
    rec = read_csv(path)
    return rec.channels, rec.v_m_s, rec.fs_hz, rec.t0_s


def mobility_main(argv=None) -> int:
    from railvib.prediction.mobility import estimate_mobility
    ap = argparse.ArgumentParser(prog="railvib mobility", description="transfer mobility from a drop-weight test")
    ap.add_argument("record", type=pathlib.Path)
    ap.add_argument("--force-column", default="force")
    ap.add_argument("--unit", default="m/s", choices=["m/s", "mm/s"])
    ap.add_argument("--window-s", type=float, default=2.0)
    ap.add_argument("--coherence-min", type=float, default=0.9)
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--plot", type=pathlib.Path)
    args = ap.parse_args(argv)
    try:
        names, data, fs, _t0 = _read_table(args.record)
        if args.force_column not in names:
            raise RecordError(f"{args.record}: no column {args.force_column!r}; columns are {names}")
        j = names.index(args.force_column)
        receivers = [n for i, n in enumerate(names) if i != j]
        vel = data[[i for i in range(len(names)) if i != j]] * (1e-3 if args.unit == "mm/s" else 1.0)
        mob = estimate_mobility(data[j], vel, fs, receivers, window_s=args.window_s, coherence_min=args.coherence_min)
        names = receivers
    except (RecordError, ValueError) as exc:
        print(f"railvib mobility: {exc}", file=sys.stderr)
        return 2
    mob.save(args.out)
    print(f"{args.out}: {mob.hits} hits, {len(names)} receivers, Δf = {mob.frequency_hz[1]:.3g} Hz")
    for i, n in enumerate(names):
        lo, hi = mob.valid_band_hz(i)
        k = int(np.argmax(np.abs(mob.values[i]) * (mob.coherence[i] >= mob.coherence_min)))
        print(f"  {n}: coherence >= {mob.coherence_min} from {lo:.1f} to {hi:.1f} Hz; largest |M| "
              f"{abs(mob.values[i, k]) * 1e6:.3g} µm/s/N at {mob.frequency_hz[k]:.1f} Hz")
    if args.plot:
        from railvib.plots import mobility_figure
        mobility_figure(args.plot, mob)
    return 0


def predict_main(argv=None) -> int:
    from railvib.evaluation import EvaluationSettings, evaluate
    from railvib.prediction.mobility import load_mobility
    from railvib.prediction.predict import force_record, predict_passage, prediction_band_hz, read_forces_csv
    from railvib.signal.meter import analyze_record
    ap = argparse.ArgumentParser(prog="railvib predict", description="predicted velocity at the receivers "
                                 "(the simulator node's pipeline: the same forces give the same velocities)")
    ap.add_argument("--forces", type=pathlib.Path, required=True, help="CSV from railvib simulate --out")
    ap.add_argument("--mobility", type=pathlib.Path, required=True, help="NPZ from railvib mobility")
    ap.add_argument("--sample-rate-hz", type=float, default=None,
                    help="resample the forces to this rate [Hz] first, anti-aliased (at most their rate; "
                    "default: their rate)")
    ap.add_argument("--line", type=int, default=2, choices=[1, 2, 3])
    ap.add_argument("--location", default="foundation", choices=["foundation", "top_floor", "floor_slab"])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--out", type=pathlib.Path)
    ap.add_argument("--plot", type=pathlib.Path)
    args = ap.parse_args(argv)
    try:
        rec, warnings = read_forces_csv(args.forces)
        if args.sample_rate_hz is not None:
            r = args.sample_rate_hz
            if not (np.isfinite(r) and 0 < r <= rec.fs_hz * (1 + 1e-9)):
                raise ValueError(f"--sample-rate-hz must be in (0, {rec.fs_hz:g}] Hz (the rate of {args.forces}), "
                                 f"got {r:g}")
            if abs(r - rec.fs_hz) > 1e-9 * rec.fs_hz:
                rec = force_record(rec, r)
        fs = rec.fs_hz
        if fs < 200:
            raise ValueError(f"forces at {fs:g} Hz: expected at least 200 Hz")
        mob = load_mobility(args.mobility)
        t, v = predict_passage(rec, mob)
        res = analyze_record(v, fs, mob.receivers)
        s = EvaluationSettings(line=args.line, location=args.location, cycles="passage")
        rep = {"receivers": {n: evaluate(res[n], s) for n in mob.receivers}}
        for i, n in enumerate(mob.receivers):
            rep["receivers"][n]["band_hz"] = list(prediction_band_hz(mob, i, fs))
        rep["forces"] = {"file": str(args.forces), "sample_rate_hz": fs, "contacts_per_row": rec.contacts_per_row,
                         "static_load_n": [float(x) for x in rec.static_n]}
        rep["warnings"] = warnings
    except (RecordError, ValueError) as exc:
        print(f"railvib predict: {exc}", file=sys.stderr)
        return 2
    for w in warnings:
        print(f"railvib predict: warning: {w}", file=sys.stderr)
    if args.out:  # every value exact to read back
        with open(args.out, "w", newline="") as fh:
            fh.write(",".join(["time_s"] + [f"{n}_m_s" for n in mob.receivers]) + "\n")
            for ti, row in zip(t.tolist(), v.T.tolist()):
                fh.write(repr(ti) + "," + ",".join(map(repr, row)) + "\n")
    if args.plot:
        from railvib.plots import prediction_figure
        prediction_figure(args.plot, t, v, mob.receivers, rep)
    if args.json:
        print(json.dumps(rep))
    else:
        for n, r in rep["receivers"].items():
            print(f"{n}: predicted PPV {r['ppv_mm_s']:.3f} mm/s at {r['dominant_frequency_hz'] or 0:.1f} Hz "
                  f"(limit {r['din4150_3']['limit_mm_s']:.2f} mm/s, {r['din4150_3']['verdict']}), "
                  f"KB_Fmax {r['kb_fmax']:.3f}; band {r['band_hz'][0]:.1f}-{r['band_hz'][1]:.1f} Hz")
    return 0
