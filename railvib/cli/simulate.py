"""``railvib simulate``: wheel/rail forces of a vehicle passing a local defect.

    railvib simulate --vehicle t2006 --speed-kmh 30 --defect pulse --height-mm 1 \\
        --length-mm 5 [--track ballasted] [--sample-rate-hz 2048] [--json] [--out forces.csv]
        [--plot forces.png]

``--json`` prints one JSON object::

    {"wheelsets": [{"name": "ws1", "impact_time_s": 0.98, "peak_force_kn": 135.9,
                    "static_load_kn": 29.7, "csv_peak_force_kn": 82.4, ...}, ...],
     "static_wheel_load_kn": 29.2, "sample_rate_hz": 2048.0, "simulation_rate_hz": 25000.0, ...}

wheelsets in vehicle order (front first); ``static_wheel_load_kn`` is the mean static
load of one wheel (vehicle weight / number of wheels), each entry's ``static_load_kn`` the
wheel's own; ``peak_force_kn`` is the true peak of the simulation (every step), and with
``--sample-rate-hz`` ``csv_peak_force_kn`` the peak of the resampled history (lower: it is
low-passed at the new Nyquist). ``--out`` writes a CSV (railvib.prediction.predict
.write_forces_csv): ``time_s,<wheelset>_n,...,<wheelset>_static_n,...,contacts_per_row``,
forces of one wheel on one rail in N, at ``sample_rate_hz``, each value exact to read back;
``railvib predict --forces`` reads it. Without ``--sample-rate-hz`` the CSV holds every step
(about 25 kHz). Bad input: a one-line error on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from railvib.io import json_out
from railvib.cli import PLOT_SUFFIXES, output_file, positive_float
from railvib.config import ConfigError


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise _UsageError(message)


def _parser() -> argparse.ArgumentParser:
    from railvib.physics.defects import DEFECT_TYPES
    ap = _Parser(prog="railvib simulate", description="Wheel/rail forces of a vehicle passing a local rail defect "
                 "(multibody vehicle on a finite-element track, Hertz contact).")
    ap.add_argument("--vehicle", required=True, help="vehicle name in config/vehicles (t2006, am96) or a YAML path")
    ap.add_argument("--speed-kmh", type=float, required=True, help="constant speed [km/h]")
    ap.add_argument("--defect", required=True, help="one of " + ", ".join(DEFECT_TYPES))
    ap.add_argument("--height-mm", type=positive_float, default=1.0, help="defect height [mm] (default 1)")
    ap.add_argument("--length-mm", type=positive_float, default=None,
                    help="defect length [mm] (default 5; 6 for rectangular_joint, seed 000; 4000 for dipped_joint, a 2α = 1 mrad per mm of depth)")
    ap.add_argument("--track", default="ballasted", help="track name in config/tracks (ballasted, slab) or a YAML path (default ballasted)")
    ap.add_argument("--dt-s", type=positive_float, default=None, help="time step [s] (default: the converged step)")
    ap.add_argument("--sample-rate-hz", type=float, default=None,
                    help="sample rate of the CSV [Hz], at most the simulation's 1/dt: the forces are resampled "
                    "to exactly this rate, anti-aliased, i.e. low-passed at the new Nyquist (flat to 0.4 x the "
                    "rate, >= 110 dB down from 0.5 x the rate), so the CSV's peaks are lower than the true peaks "
                    "printed (default: every step, 1/dt)")
    ap.add_argument("--rails", default="both", choices=["both", "left", "right"],
                    help="the rails the defect is on (default both: the half-vehicle model; one rail: the vehicle "
                         "with roll on a two-rail track, two force rows per wheelset, ~3x slower)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--out", type=output_file(".csv"), help="write the forces to this CSV file (with each wheelset's static load and the "
                    "contacts per row: what railvib predict --forces needs)")
    ap.add_argument("--plot", type=output_file(*PLOT_SUFFIXES), help="write a plot of the forces to this file "
                    "(PNG, PDF or SVG)")
    return ap


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return _run(argv)
    except _UsageError as exc:
        print(f"railvib simulate: error: {exc}", file=sys.stderr)
        return 2


def _run(argv) -> int:
    from railvib.physics import ConvergenceError, Defect, simulate_passage
    from railvib.physics.defects import DEFECT_TYPES
    from railvib.physics.passage import MAX_SPEED_M_S
    from railvib.physics.track import available_tracks, track_path
    from railvib.physics.vehicle import available_vehicles, vehicle_path
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    if not vehicle_path(args.vehicle).is_file():
        raise _UsageError(f"unknown vehicle {args.vehicle!r}: expected one of {', '.join(available_vehicles())} "
                          "or a YAML file")
    if not track_path(args.track).is_file():
        raise _UsageError(f"unknown track {args.track!r}: expected one of {', '.join(available_tracks())} "
                          "or a YAML file")
    if args.defect not in DEFECT_TYPES:
        raise _UsageError(f"unknown defect type {args.defect!r}: expected one of {', '.join(DEFECT_TYPES)}")
    if not (np.isfinite(args.speed_kmh) and 0 < args.speed_kmh <= MAX_SPEED_M_S * 3.6):
        raise _UsageError(f"--speed-kmh must be in (0, {MAX_SPEED_M_S * 3.6:g}], got {args.speed_kmh:g}")
    from railvib.physics.defects import default_length_mm
    length_mm = args.length_mm if args.length_mm is not None else default_length_mm(args.defect)
    try:
        defect = Defect(args.defect, args.height_mm * 1e-3, length_mm * 1e-3, rails=args.rails)
        if args.sample_rate_hz is not None:
            from railvib.physics import default_time_step, load_vehicle
            dt = args.dt_s or default_time_step(load_vehicle(args.vehicle), defect, args.speed_kmh / 3.6)
            if not (np.isfinite(args.sample_rate_hz) and 0 < args.sample_rate_hz <= 1 / dt * (1 + 1e-9)):
                raise ValueError(f"--sample-rate-hz must be in (0, {1 / dt:g}] Hz (the simulation's rate, 1/dt), "
                                 f"got {args.sample_rate_hz:g}")
        res = simulate_passage(args.vehicle, args.track, defect, args.speed_kmh / 3.6, args.dt_s)
    except (ConfigError, ValueError, ConvergenceError) as exc:
        raise _UsageError(str(exc).replace("\n", " ")) from None
    from railvib.prediction.predict import force_record, write_forces_csv
    from railvib.signal.resample import passband_hz
    # a rate within 1e-9 of the simulation's is the simulation's: every step, unfiltered
    resampled = (args.sample_rate_hz is not None
                 and abs(args.sample_rate_hz - res.sample_rate_hz) > 1e-9 * res.sample_rate_hz)
    rec = force_record(res, args.sample_rate_hz if resampled else None)
    if args.out:
        write_forces_csv(args.out, rec)
    if args.plot:
        _plot(res, args.plot)
        print(f"railvib simulate: figure written to {args.plot}", file=sys.stderr)
    summary = {
        "wheelsets": [{"name": n, "rail": rl, "impact_time_s": round(float(t), 4), "peak_force_kn": round(float(p) / 1e3, 3),
                       "static_load_kn": round(float(s) / 1e3, 3),
                       # time the wheel was off the rail (F = 0) after the impact [s]
                       "contact_loss_s": round(float(np.sum(f <= 0.0) / res.sample_rate_hz), 5),
                       # the peak of the CSV's (resampled, low-passed) history [kN]
                       **({"csv_peak_force_kn": round(float(c.max()) / 1e3, 3)} if resampled else {})}
                      for n, rl, t, p, s, f, c in zip(rec.names, res.rails, res.impact_time_s, res.peak_force_n,
                                                      res.static_wheel_load_n, res.force_n, rec.force_n)],
        "static_wheel_load_kn": round(float(np.mean(res.static_wheel_load_n)) / 1e3, 3),
        "vehicle": res.vehicle_name, "track": res.track_name, "defect": defect.kind, "rails": defect.rails,
        "height_mm": args.height_mm, "length_mm": length_mm, "speed_kmh": args.speed_kmh,
        "dt_s": res.dt_s, "dt_coarse_s": res.dt_coarse_s, "dt_rolling_s": res.dt_rolling_s,
        "sample_rate_hz": rec.fs_hz, "simulation_rate_hz": res.sample_rate_hz,
        "csv_passband_hz": passband_hz(res.sample_rate_hz, rec.fs_hz) if resampled else res.sample_rate_hz / 2,
        "contacts_per_row": res.contacts_per_row, "compute_time_s": round(res.compute_time_s, 3),
    }
    if args.json:
        print(json_out.dumps(summary))
    else:
        print(f"{res.vehicle_name} at {args.speed_kmh:g} km/h over a {defect.kind} ({args.height_mm:g} mm x "
              f"{length_mm:g} mm) on {res.track_name} track; static wheel load "
              f"{summary['static_wheel_load_kn']:.1f} kN")
        for w in summary["wheelsets"]:
            loss = f", off the rail for {w['contact_loss_s'] * 1e3:.1f} ms" if w["contact_loss_s"] > 0 else ""
            csv_peak = f", {w['csv_peak_force_kn']:.1f} kN in the CSV" if resampled else ""
            print(f"  {w['name']:>6}  reaches the defect at {w['impact_time_s']:.3f} s  "
                  f"peak {w['peak_force_kn']:.1f} kN{csv_peak} (static {w['static_load_kn']:.1f} kN){loss}")
        if resampled:
            print(f"forces resampled from {res.sample_rate_hz:g} Hz to {rec.fs_hz:g} Hz, low-passed at the new "
                  f"Nyquist (flat to {summary['csv_passband_hz']:g} Hz): their peaks are lower than the true ones")
    return 0


def _plot(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(10, 4))
    from railvib.prediction.predict import force_record
    for name, f in zip(force_record(res).names, res.force_n):
        ax.plot(res.time_s, f / 1e3, lw=0.7, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wheel/rail force [kN]")
    ax.set_title(f"{res.vehicle_name} at {res.speed_m_s * 3.6:g} km/h, {res.defect.kind if res.defect else ''}")
    ax.legend(ncol=min(len(res.wheelset_names), 6), fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


