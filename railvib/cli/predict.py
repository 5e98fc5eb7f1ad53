"""``railvib mobility DROPTEST.csv`` and ``railvib predict``: the experimental half of the hybrid method.

    railvib mobility DROP.csv --force-column force [--unit mm/s] [--window-s 2] --out M.npz [--json] [--plot M.png]
        DROP.csv: time [s], the impact force [N], and one velocity column per receiver
        (named <sensor>/<axis> or any name); prints the hits used and rejected (with the reason),
        the trusted band of every receiver (coherence and force autospectrum) and the exponential
        window's added damping; warns when a band misses 10–80 Hz. Out-of-range options: exit 2.
    railvib predict --forces F.csv --mobility M.npz [--sample-rate-hz R] [--json] [--out V.csv] [--plot V.png]
        F.csv: the output of railvib simulate --out (time_s, one column per wheelset in N, their
        static loads and contacts per row; an older CSV without them: static load from the first
        sample, 2 contacts per row, with a warning); the pipeline of the simulator node
        (railvib.prediction.predict.predict_passage, optionally resampled to R first); prints
        predicted PPV, dominant frequency and KB_Fmax per receiver (DIN 4150-3 line 2 foundation
        limit unless --line/--location say otherwise). --out V.csv: every value exact.
"""
from __future__ import annotations

import pathlib
import sys

import numpy as np

from railvib.io import json_out
from railvib.cli import PLOT_SUFFIXES, Parser, number, output_file, parse_args, positive_float
from railvib.io.tabular import RecordError, read_csv


def _read_table(path):
    """(column names without time, values [n_columns, n], fs) of a CSV with a time column, unscaled."""
    rec = read_csv(path)
    return rec.channels, rec.v_m_s, rec.fs_hz, rec.t0_s


def mobility_report(mob, out=None) -> dict:
    """The JSON form of ``railvib mobility``: hits, rejections, per receiver the trusted band, windows and
    the random error of |H1| in the band (``Mobility.magnitude_random_error``)."""
    rec = {}
    for i, n in enumerate(mob.receivers):
        lo, hi = mob.valid_band_hz(i)
        clo, chi = mob.coherence_band_hz(i)
        ok = mob.trusted(i)
        k = int(np.argmax(np.abs(mob.values[i]) * ok)) if ok.any() else None
        tau = None if mob.exp_tau_s is None else float(mob.exp_tau_s[i])
        eps = mob.magnitude_random_error[i][ok] if ok.any() else None
        rec[n] = {"band_hz": None if not np.isfinite(lo) else [lo, hi],
                  "coherence_band_hz": None if not np.isfinite(clo) else [clo, chi],
                  "largest_mobility_um_s_per_n": None if k is None else float(abs(mob.values[i, k]) * 1e6),
                  "largest_mobility_at_hz": None if k is None else float(mob.frequency_hz[k]),
                  "exp_tau_s": None if tau is None or not np.isfinite(tau) else tau,
                  "added_decay_rate_1_s": mob.decay_rate_1_s(i),
                  "decay_ratio": None if mob.decay_ratio is None else float(mob.decay_ratio[i]),
                  "resonance": mob.resonance(i),
                  # the random error of |H1| over the trusted band (Bendat & Piersol): median and largest
                  "magnitude_random_error": None if eps is None else
                  {"median": float(np.median(eps)), "max": float(np.max(eps))}}
    return {"out": None if out is None else str(out), "fs_hz": mob.fs_hz, "df_hz": float(mob.frequency_hz[1]),
            "hits_detected": mob.hits_detected, "hits_used": mob.hits_used, "rejected": dict(mob.rejected),
            "hit_log": mob.hit_log, "coherence_min": mob.coherence_min, "force_drop_db": mob.force_drop_db,
            "force_limit_hz": None if not np.isfinite(mob.force_limit_hz()) else mob.force_limit_hz(),
            "force_window_s": mob.force_window_s, "receivers": rec, "warnings": mob.band_warnings()}


def mobility_main(argv=None) -> int:
    from railvib.prediction.mobility import estimate_mobility, format_rejected
    ap = Parser(prog="railvib mobility", description="transfer mobility from a drop-weight test")
    ap.add_argument("record", type=pathlib.Path, help="drop-weight CSV: time [s], the impact force [N], one "
                    "velocity column per receiver (named <sensor>/<axis>)")
    ap.add_argument("--force-column", default="force", help="name of the force column (default force)")
    ap.add_argument("--unit", default="m/s", choices=["m/s", "mm/s"], help="unit of the response columns")
    ap.add_argument("--window-s", type=number(0), default=2.0, help="record window per hit [s]")
    ap.add_argument("--pre-s", type=number(0), default=0.1, help="window start before the force peak [s]")
    ap.add_argument("--coherence-min", type=number(0, 1), default=0.9, help="trusted where the coherence γ² ≥ this [-], in (0, 1]")
    ap.add_argument("--force-drop-db", type=number(0), default=20.0,
                    help="trusted where the force autospectrum is within this of its low-frequency level [dB]")
    ap.add_argument("--threshold-n", type=number(0), help="hit detection level above the median force [N]")
    ap.add_argument("--double-hit-ratio", type=number(0, 1, hi_open=True), default=0.1,
                    help="a second force pulse above this fraction of the peak rejects the hit [-] (default 0.1)")
    ap.add_argument("--decay-max", type=number(0, 1, hi_open=True), default=0.01,
                    help="energy check: largest energy fraction in the last 10 %% of the window [-]")
    ap.add_argument("--exp-tau-s", type=number(0, allow=("auto", "off")), default="auto",
                    help="exponential window time constant [s], auto or off")
    ap.add_argument("--no-force-window", action="store_true", help="do not window the force (noise-biased H1)")
    ap.add_argument("--force-full-scale", type=number(0), help="ADC full scale of the force channel [N]")
    ap.add_argument("--full-scale", type=number(0), help="ADC full scale of the response channels [m/s, or mm/s with --unit mm/s]")
    ap.add_argument("--out", type=output_file(".npz"), required=True, help="the mobility file to write (.npz)")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    ap.add_argument("--plot", type=output_file(*PLOT_SUFFIXES), help="write |M|, phase and coherence per receiver "
                    "(PNG, PDF or SVG)")
    args = ap.parse_args(argv)
    scale = 1e-3 if args.unit == "mm/s" else 1.0
    tau = {"auto": None, "off": float("inf")}.get(args.exp_tau_s, args.exp_tau_s)
    try:
        if args.pre_s >= args.window_s / 2:
            raise ValueError(f"--pre-s {args.pre_s:g}: expected less than half of --window-s ({args.window_s:g} s)")
        names, data, fs, t0 = _read_table(args.record)
        if args.force_column not in names:
            raise RecordError(f"{args.record}: no column {args.force_column!r}; columns are {names}")
        j = names.index(args.force_column)
        receivers = [n for i, n in enumerate(names) if i != j]
        vel = data[[i for i in range(len(names)) if i != j]] * scale
        mob = estimate_mobility(data[j], vel, fs, receivers, window_s=args.window_s, pre_s=args.pre_s,
                                coherence_min=args.coherence_min, force_drop_db=args.force_drop_db,
                                threshold_n=args.threshold_n, double_hit_ratio=args.double_hit_ratio,
                                decay_max=args.decay_max, exp_tau_s=tau, force_window=not args.no_force_window,
                                force_full_scale_n=args.force_full_scale,
                                full_scale_m_s=None if args.full_scale is None else args.full_scale * scale)
    except (RecordError, ValueError) as exc:
        print(f"railvib mobility: {args.record}: {exc}" if str(args.record) not in str(exc)
              else f"railvib mobility: {exc}", file=sys.stderr)
        return 2
    for h in mob.hit_log:
        h["time_s"] += t0
    mob.save(args.out)
    rep = mobility_report(mob, args.out)
    if args.json:
        print(json_out.dumps(rep))
    else:
        fw = "not windowed" if mob.force_window_s is None else f"force window {mob.force_window_s * 1e3:.1f} ms"
        lim = rep["force_limit_hz"]
        print(f"{args.out}: {mob.hits_used} of {mob.hits_detected} hits used "
              f"(rejected: {format_rejected(mob.rejected)}), "
              f"{len(receivers)} receivers, Δf = {rep['df_hz']:.3g} Hz; {fw}; force autospectrum "
              + (f"{mob.force_drop_db:g} dB down at {lim:.1f} Hz" if lim is not None
                 else f"within {mob.force_drop_db:g} dB up to {mob.frequency_hz[-1]:.1f} Hz"))
        for h in mob.hit_log:
            if h["status"] != "used":
                print(f"  hit at {h['time_s']:.3f} s ({h['peak_n'] / 1e3:.3g} kN): {h['status']} {h['detail']}")
        for n, r in rep["receivers"].items():
            band = "no trusted band" if r["band_hz"] is None else \
                f"trusted {r['band_hz'][0]:.1f}–{r['band_hz'][1]:.1f} Hz"
            line = f"  {n}: {band} (coherence >= {mob.coherence_min:g} and force within {mob.force_drop_db:g} dB)"
            if r["largest_mobility_at_hz"] is not None:
                line += (f"; largest |M| {r['largest_mobility_um_s_per_n']:.3g} µm/s/N at "
                         f"{r['largest_mobility_at_hz']:.1f} Hz")
            print(line)
            if r["exp_tau_s"] is not None:
                res = r["resonance"]
                txt = (f"    exponential window τ = {r['exp_tau_s']:.3g} s adds the decay rate σ = "
                       f"{r['added_decay_rate_1_s']:.3g} 1/s to every mode (damping ratio + σ/ω)")
                if res is not None and np.isfinite(res["zeta_corrected"]):
                    txt += (f"; peak at {res['frequency_hz']:.1f} Hz: damping {res['zeta_measured']:.3f} measured, "
                            f"{res['zeta_corrected']:.3f} corrected; |M| there {-res['peak_bias_db']:.2g} dB low")
                print(txt)
    for w in rep["warnings"]:
        print(f"railvib mobility: warning: {w}", file=sys.stderr)
    if args.plot:
        from railvib.plots import mobility_figure
        mobility_figure(args.plot, mob)
    return 0


def _passage_parser_args(ap):
    from railvib.physics.defects import DEFECT_TYPES
    g = ap.add_argument_group("the passage (instead of --forces: simulated here, with the full interval)")
    g.add_argument("--vehicle", help="vehicle name in config/vehicles (t2006, am96) or a YAML path")
    g.add_argument("--track", default="ballasted", help="track name in config/tracks or a YAML path (default ballasted)")
    g.add_argument("--defect", choices=DEFECT_TYPES, help="the defect's type")
    g.add_argument("--height-mm", type=number(0, 50), default=1.0, help="defect height [mm] (default 1)")
    g.add_argument("--length-mm", type=number(0), default=None, help="defect length [mm] (default as railvib simulate's)")
    g.add_argument("--speed-kmh", type=number(0, 360), help="speed [km/h]")
    g.add_argument("--rails", default="both", choices=["both", "left", "right"], help="the rails the defect is on")
    u = ap.add_argument_group("the interval")
    u.add_argument("--confidence", type=number(0, 1, hi_open=True), default=0.9,
                   help="the interval's confidence [-]: the probability that it holds a next draw (Wilks; default 0.9)")
    u.add_argument("--samples", type=number(10, 5000, lo_open=False, integer=True), default=None,
                   help="Monte Carlo samples [-] (default 96)")
    u.add_argument("--seed", type=number(0, lo_open=False, integer=True), default=0, help="the draws' seed [-] (default 0)")
    u.add_argument("--speed-sd-kmh", type=number(0, 100, lo_open=False), default=0.0,
                   help="standard deviation of the speed [km/h] (a speed estimated from the axle impacts; default 0)")
    u.add_argument("--height-range-mm", default=None, help="LOW,HIGH [mm]: the defect height's interval "
                   "(railvib invert's; default: the height is known)")
    u.add_argument("--no-interval", action="store_true", help="the nominal prediction only")


def _height_range(text):
    if text is None:
        return None
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"--height-range-mm: expected LOW,HIGH in mm, got {text!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi <= 50):
        raise ValueError(f"--height-range-mm: expected 0 < LOW <= HIGH <= 50 mm, got {text!r}")
    return lo * 1e-3, hi * 1e-3


def predict_main(argv=None) -> int:
    from railvib.evaluation import EvaluationSettings, evaluate
    from railvib.prediction import uncertainty as unc
    from railvib.prediction.mobility import load_mobility
    from railvib.prediction.predict import force_record, predict_passage, prediction_band_hz, read_forces_csv
    from railvib.signal.meter import analyze_record
    ap = Parser(prog="railvib predict", description="predicted velocity at the receivers, with its interval "
                                 "(the simulator node's pipeline: the same forces give the same velocities)")
    ap.add_argument("--forces", type=pathlib.Path, help="CSV from railvib simulate --out (or give the passage: "
                    "--vehicle, --defect, --speed-kmh)")
    ap.add_argument("--mobility", type=pathlib.Path, help="NPZ from railvib mobility")
    ap.add_argument("--site", help="a site (name in config/sites or a YAML path): its prediction mobility, "
                    "instead of --mobility")
    ap.add_argument("--sample-rate-hz", type=positive_float, default=None,
                    help="resample the forces to this rate [Hz] first, anti-aliased (at most their rate; "
                    "default: their rate; a simulated passage: 2048)")
    ap.add_argument("--line", type=int, default=2, choices=[1, 2, 3],
                    help="DIN 4150-3 building line of the verdict [-] (default 2)")
    ap.add_argument("--location", default="foundation", choices=["foundation", "top_floor", "floor_slab"],
                    help="DIN 4150-3 location of the receivers (default foundation)")
    _passage_parser_args(ap)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--out", type=output_file(".csv"), help="write the predicted velocities [m/s] to this CSV")
    ap.add_argument("--plot", type=output_file(*PLOT_SUFFIXES), help="write the predicted velocities and spectra "
                    "(PNG, PDF or SVG)")
    args = parse_args(ap, argv)
    if isinstance(args, int):
        return args
    from railvib.config import ConfigError
    from railvib.physics import ConvergenceError, Defect
    try:
        if (args.forces is None) == (args.vehicle is None):
            raise ValueError("give either --forces F.csv or the passage (--vehicle, --defect, --speed-kmh)")
        if (args.mobility is None) == (args.site is None):
            raise ValueError("give either --mobility M.npz or --site SITE")
        if args.site is not None:
            from railvib.prediction.site import load_site
            from railvib.prediction.study import site_paths
            mob = load_site(site_paths(args.site)[0]).prediction_mobility
            mob_src = f"site {args.site}"
        else:
            mob = load_mobility(args.mobility)
            mob_src = str(args.mobility)
        samples = args.samples or unc.DEFAULT_SAMPLES
        warnings = []
        ens = None
        if args.forces is not None:
            for opt in ("defect", "speed_kmh"):
                if getattr(args, opt) is not None:
                    raise ValueError(f"--{opt.replace('_', '-')} describes a passage to simulate: not with --forces")
            rec, warnings = read_forces_csv(args.forces)
            if args.sample_rate_hz is not None:
                r = args.sample_rate_hz
                if not (np.isfinite(r) and 0 < r <= rec.fs_hz * (1 + 1e-9)):
                    raise ValueError(f"--sample-rate-hz must be in (0, {rec.fs_hz:g}] Hz (the rate of {args.forces}), "
                                     f"got {r:g}")
                if abs(r - rec.fs_hz) > 1e-9 * rec.fs_hz:
                    rec = force_record(rec, r)
            src = str(args.forces)
            if not args.no_interval:
                if args.speed_sd_kmh or args.height_range_mm:
                    raise ValueError("--speed-sd-kmh and --height-range-mm need the passage (--vehicle, --defect, "
                                     "--speed-kmh), not --forces")
                ens = unc.fixed_force_ensemble(rec, samples)
                warnings.append(f"{args.forces}: its vehicle, track and defect are not known to railvib predict: the "
                                "interval holds the mobility's random error only (give the passage instead of --forces "
                                "for the vehicle, track and contact inputs too)")
        else:
            if args.defect is None or args.speed_kmh is None:
                raise ValueError("a simulated passage needs --defect and --speed-kmh")
            from railvib.physics.defects import default_length_mm
            length_mm = args.length_mm if args.length_mm is not None else default_length_mm(args.defect)
            defect = Defect(args.defect, args.height_mm * 1e-3, length_mm * 1e-3, rails=args.rails)
            pi = unc.PassageInputs(args.vehicle, args.track, defect, args.speed_kmh / 3.6, args.speed_sd_kmh / 3.6,
                                   _height_range(args.height_range_mm), model=True)
            fs_sim = args.sample_rate_hz or 2048.0
            if args.no_interval:
                from railvib.physics import simulate_passage
                rec = force_record(simulate_passage(pi.vehicle, pi.track, defect, pi.speed_m_s), fs_sim)
            else:
                ens = unc.force_ensemble(pi, samples, args.seed, fs_sim, progress="stderr")
                rec = ens.nominal
            src = (f"{pi.vehicle.name} at {args.speed_kmh:g} km/h over a {defect.kind} of {args.height_mm:g} mm "
                   f"on {pi.track.name}")
        fs = rec.fs_hz
        if fs < 200:
            raise ValueError(f"forces at {fs:g} Hz: expected at least 200 Hz")
        warnings += mob.band_warnings()
        t, v = predict_passage(rec, mob)
        res = analyze_record(v, fs, mob.receivers)
        s = EvaluationSettings(line=args.line, location=args.location, cycles="passage")
        rep = {"receivers": {n: evaluate(res[n], s) for n in mob.receivers}}
        first = mob.left if hasattr(mob, "left") else mob
        for i, n in enumerate(mob.receivers):
            rep["receivers"][n]["band_hz"] = list(prediction_band_hz(first, i, fs))
        if ens is not None:
            iv = unc.propagate(ens, mob, args.confidence, line=args.line, location=args.location, seed=args.seed + 1)
            for n in mob.receivers:
                rep["receivers"][n]["interval"] = iv.as_dict(n)
            rep["interval_inputs"] = [i.as_dict() for i in iv.inputs] + [
                {"kind": "mobility", "key": "mobility", "label": "mobility (measurement)", "scale": "normal",
                 "fields": "every line: |M| (1 + ε z), phase + ε z; ε = Mobility.magnitude_random_error"}]
            rep["interval_from_cache"] = bool(ens.from_cache)
        rep["forces"] = {"file": str(args.forces) if args.forces else None, "passage": src, "sample_rate_hz": fs,
                         "contacts_per_row": rec.contacts_per_row,
                         "static_load_n": [float(x) for x in rec.static_n]}
        from railvib.analyze import plausibility_warnings
        warnings += plausibility_warnings(rep["receivers"], f"{src} through {mob_src}",
                                          question="are the forces in N and the mobility in (m/s)/N?")
        rep["warnings"] = warnings
    except (RecordError, ValueError, ConfigError, ConvergenceError) as exc:
        print(f"railvib predict: {str(exc).splitlines()[0] if exc.args else exc}", file=sys.stderr)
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
        print(json_out.dumps(rep))
    else:
        for n, r in rep["receivers"].items():
            iv = r.get("interval")
            src_ = iv["largest_source"] if iv else ""
            conf = min(args.confidence, iv["achieved_confidence"]) if iv else args.confidence   # what the draws give
            ppv = unc.format_interval(r["ppv_mm_s"], iv["ppv_mm_s"] if iv else (None, None), src_, "mm/s", 3, conf)
            kb = unc.format_interval(r["kb_fmax"], iv["kb_fmax"] if iv else (None, None), "", "", 3, conf)
            verdict = r["din4150_3"]["verdict"]
            util = iv["din4150_3_utilisation"] if iv else (None, None)
            if util[1] is not None and util[1] > 1 >= (r["din4150_3"]["utilisation"] or 0):
                verdict += ", exceeded at the interval's high end"
            elif util[0] is not None and util[0] <= 1 < (r["din4150_3"]["utilisation"] or 0):
                verdict += ", not at the interval's low end"
            print(f"{n}: predicted PPV {ppv} at {r['dominant_frequency_hz'] or 0:.1f} Hz "
                  f"(limit {r['din4150_3']['limit_mm_s']:.2f} mm/s, {verdict}), "
                  f"KB_Fmax {kb}; band {r['band_hz'][0]:.1f}-{r['band_hz'][1]:.1f} Hz")
    return 0
