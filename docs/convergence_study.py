"""Mesh and time-step convergence of the passage model (issue 9, item 3): writes docs/convergence.md.
Run: ./run python docs/convergence_study.py [--quick] [--no-write]

For the T2006 tram (config/vehicles/t2006.yaml) on the ballasted track (config/tracks/ballasted.yaml,
read as it is now: only ``elements_per_bay`` is varied) over a 1 mm step-up and a 1 mm × 5 mm pulse at
20, 50 and 80 km/h, the whole passage (six impacts) is simulated with 1–4 Euler–Bernoulli elements
per sleeper bay and the time step rule's step dt (passage.default_time_step), dt/2 and dt/4; the
coarse steps away from the defect keep their factors, so they shrink with dt. The reference, "the
finest", is 4 elements per bay at dt/4 with the fine step throughout (coarse_factor = 1).

Two quantities, each with its deviation from the finest:

* the peak contact force [kN]: the largest force of any wheel over the passage;
* the PPV [mm/s] at a receiver: railvib.prediction.predict.predict_velocity applied to
  PassageResult.total_dynamic_force_n() with an analytic mobility, a single-degree-of-freedom
  band-pass M(ω) = 1e-7 · 2jζωω0 / (ω0² − ω² + 2jζωω0) · exp(−jω · 7 m / 150 m/s) [(m/s)/N]
  (f0 = 22 Hz, ζ = 0.35, 7 m at 150 m/s), coherence 1 over 0.5–200 Hz, band 10–90 Hz.

--quick: one case (pulse, 50 km/h) only, nothing written.
"""
from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from railvib.physics import Defect, default_time_step, load_vehicle, simulate_passage  # noqa: E402
from railvib.physics.passage import DEFAULT_COARSE_FACTOR, DEFAULT_ROLLING_FACTOR  # noqa: E402
from railvib.physics.track import load_track  # noqa: E402
from railvib.prediction.mobility import Mobility  # noqa: E402
from railvib.prediction.predict import predict_velocity  # noqa: E402

VEHICLE = "t2006"
TRACK = "ballasted"
DEFECTS = {"step_up 1 mm": Defect("step_up", 1e-3), "pulse 1 mm x 5 mm": Defect("pulse", 1e-3, 5e-3)}
SPEEDS_KMH = (20, 50, 80)
MESHES = (1, 2, 3, 4)
DT_DIVISORS = (1, 2, 4)
LEAD_IN_S = 0.2   # plain track before the first impact [s]: the run starts in static equilibrium
RUN_OUT_S = 0.3   # after the last wheelset has crossed the defect [s] (the receiver response decays in ~0.1 s)
BAND_HZ = (10.0, 90.0)
PEAK_TOL, PPV_TOL = 0.01, 0.005  # what the default must meet against the finest


def analytic_mobility(f0_hz=22.0, zeta=0.35, delay_s=7 / 150, level=1e-7) -> Mobility:
    """The SDOF band-pass mobility of the module docstring on 0.5–200 Hz, one receiver."""
    f = np.arange(0.5, 200.0 + 1e-9, 0.5)
    w, w0 = 2 * np.pi * f, 2 * np.pi * f0_hz
    values = level * (2j * zeta * w * w0) / (w0**2 - w**2 + 2j * zeta * w * w0) * np.exp(-1j * w * delay_s)
    return Mobility(f, values[None, :], np.ones((1, f.size)), ["receiver"], 1, 2 * f[-1])


MOBILITY = analytic_mobility()


def ppv_mm_s(res) -> float:
    """PPV [mm/s] at the receiver of the total dynamic force of a passage."""
    v = predict_velocity(MOBILITY, res.total_dynamic_force_n()[None, :], res.sample_rate_hz, static_n=np.zeros(1),
                         band_hz=BAND_HZ)
    return float(np.abs(v[0]).max() * 1e3)


def run(defect, speed_kmh, elements_per_bay, dt_divisor, coarse=True, **kw):
    """(peak force [kN], PPV [mm/s], wall time [s]) of one passage."""
    trk = dataclasses.replace(load_track(TRACK), elements_per_bay=elements_per_bay)
    v = speed_kmh / 3.6
    dt = default_time_step(load_vehicle(VEHICLE), defect, v) / dt_divisor
    t0 = time.perf_counter()
    res = simulate_passage(VEHICLE, trk, defect, v, dt, lead_in_s=LEAD_IN_S, run_out_s=RUN_OUT_S,
                           coarse_factor=None if coarse else 1, **kw)
    wall = time.perf_counter() - t0
    return float(res.peak_force_n.max() / 1e3), ppv_mm_s(res), wall


def study(cases):
    """{case: {column: (peak kN, PPV mm/s, wall s)}}, columns (n_e, divisor) and "ref"."""
    out = {}
    for name, defect, kmh in cases:
        row = {}
        for ne in MESHES:
            for k in DT_DIVISORS:
                row[(ne, k)] = run(defect, kmh, ne, k)
        row["ref"] = run(defect, kmh, MESHES[-1], DT_DIVISORS[-1], coarse=False)
        out[f"{name}, {kmh} km/h"] = row
        print(f"  {name}, {kmh} km/h done", file=sys.stderr)
    return out


def _dev(x, ref):
    return 100.0 * (x - ref) / ref


def tables(results, default_ne) -> str:
    cols = [(ne, k) for ne in MESHES for k in DT_DIVISORS]
    head = ["case"] + [f"{ne} el/bay, dt/{k}" if k > 1 else f"{ne} el/bay, dt" for ne, k in cols] + ["finest"]
    lines = []
    for qi, (title, unit) in enumerate((("Peak contact force", "kN"), ("PPV at the receiver", "mm/s"))):
        lines += [f"### {title} [{unit}] (deviation from the finest)", "",
                  "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for case, row in results.items():
            ref = row["ref"][qi]
            cells = []
            for c in cols:
                x = row[c][qi]
                s = f"{x:.2f} ({_dev(x, ref):+.2f} %)"
                cells.append(f"**{s}**" if c == (default_ne, 1) else s)
            lines.append(f"| {case} | " + " | ".join(cells) + f" | {ref:.2f} |")
        lines.append("")
    # wall time of the default and of the finer meshes at the default step (whole passage)
    lines += ["### Wall time of one passage [s] (this machine, shared; dt: the default step, default coarse steps)", "",
              "| case | " + " | ".join(f"{ne} el/bay" for ne in MESHES) + " | finest |",
              "|" + "---|" * (len(MESHES) + 2)]
    for case, row in results.items():
        lines.append(f"| {case} | " + " | ".join(f"{row[(ne, 1)][2]:.2f}" for ne in MESHES) + f" | {row['ref'][2]:.2f} |")
    lines.append("")
    return "\n".join(lines)


def worst(results, default_ne):
    """Largest |deviation| [%] of the default (peak, PPV) over the cases."""
    peak = max(abs(_dev(r[(default_ne, 1)][0], r["ref"][0])) for r in results.values())
    ppv = max(abs(_dev(r[(default_ne, 1)][1], r["ref"][1])) for r in results.values())
    return peak, ppv


def reference_spread(results):
    """How well the finest is itself converged [%], worst over the cases: (peak, PPV) change
    from 3 to 4 elements per bay at dt/4, and from dt/2 to dt/4 at 4 elements per bay."""
    ne, k = MESHES[-1], DT_DIVISORS[-1]
    mesh = [max(abs(_dev(r[(ne - 1, k)][q], r[(ne, k)][q])) for r in results.values()) for q in (0, 1)]
    step = [max(abs(_dev(r[(ne, k // 2)][q], r[(ne, k)][q])) for r in results.values()) for q in (0, 1)]
    return mesh, step


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="pulse at 50 km/h only; nothing written")
    ap.add_argument("--no-write", action="store_true", help="print the table only")
    args = ap.parse_args()
    simulate_passage(VEHICLE, TRACK, Defect("pulse", 1e-3, 5e-3), 10.0, duration_s=0.01)  # JIT compile / load cache
    if args.quick:
        cases = [("pulse 1 mm x 5 mm", DEFECTS["pulse 1 mm x 5 mm"], 50)]
    else:
        cases = [(n, d, s) for n, d in DEFECTS.items() for s in SPEEDS_KMH]
    trk = load_track(TRACK)
    default_ne = trk.elements_per_bay
    results = study(cases)
    peak, ppv = worst(results, default_ne)
    ok = peak <= 100 * PEAK_TOL and ppv <= 100 * PPV_TOL
    v = load_vehicle(VEHICLE)
    dts = ", ".join(f"{default_time_step(v, d, s / 3.6) * 1e6:.1f} µs ({n.split()[0]}, {s} km/h)"
                    for n, d, s in cases)
    body = tables(results, default_ne)
    summary = (f"Default: {default_ne} elements per bay (config/tracks/{TRACK}.yaml), the step of "
               f"default_time_step ({dts}), coarse factors {DEFAULT_COARSE_FACTOR} and "
               f"{DEFAULT_COARSE_FACTOR * DEFAULT_ROLLING_FACTOR}. Worst deviation of the default from the finest: "
               f"peak {peak:.2f} %, PPV {ppv:.2f} % (required: {100 * PEAK_TOL:g} % and {100 * PPV_TOL:g} %: "
               f"{'met' if ok else 'NOT met'}).")
    mesh, step = reference_spread(results)
    default_wall = np.mean([r[(default_ne, 1)][2] for r in results.values()])
    fine_wall = np.mean([r[(MESHES[-1], 1)][2] for r in results.values()])
    one = [_dev(r[(1, 1)][0], r["ref"][0]) for r in results.values()]
    summary += (f"\n\nHow far the finest is itself converged: from 3 to 4 elements per bay at dt/4 the peak "
                f"moves by up to {mesh[0]:.2f} % and the PPV by {mesh[1]:.2f} %; from dt/2 to dt/4 at 4 elements "
                f"per bay by {step[0]:.2f} % and {step[1]:.2f} %. The step moves the peak non-monotonically: "
                f"the peak is a maximum sampled at the steps, of a pulse about 1 ms long. One element per bay "
                f"gives a peak {min(one):+.1f} % to {max(one):+.1f} % off. Runtime: 4 elements per bay at the "
                f"default step take {fine_wall / default_wall:.1f} times the default's wall time (mean over the "
                f"cases).")
    print(body)
    print(summary)
    if not (args.quick or args.no_write):
        write_doc(body, summary, trk)
    return 0


def write_doc(body, summary, trk):
    fo = trk.foundation
    text = f"""# Mesh and time-step convergence

Generated by `./run python docs/convergence_study.py` (issue 9, item 3); do not edit by hand.

T2006 tram (`config/vehicles/t2006.yaml`) on the ballasted track (`config/tracks/ballasted.yaml` as
it was when the study ran: sleeper spacing {trk.sleeper_spacing_m:g} m, foundation damping
{fo.damping_n_s_m:.4g} N s/m), whole passage (six impacts, lead-in {LEAD_IN_S:g} s, run-out {RUN_OUT_S:g} s).
Columns: Euler–Bernoulli rail elements per sleeper bay (1–4) and the time step (dt from
`passage.default_time_step`, then dt/2 and dt/4; the coarse steps away from the defect keep their
factors, so they shrink with dt). "finest": 4 elements per bay, dt/4, the fine step throughout
(`coarse_factor=1`). The default is in bold.

- Peak contact force: the largest force of any wheel on one rail over the passage.
- PPV: `predict_velocity` of `PassageResult.total_dynamic_force_n()` through an analytic mobility,
  M(ω) = 1e-7 · 2jζωω0 / (ω0² − ω² + 2jζωω0) · exp(−jω · 7/150 s) (m/s)/N, f0 = 22 Hz, ζ = 0.35,
  coherence 1 over 0.5–200 Hz, band 10–90 Hz.

{summary}

{body}
The test at the default, `tests/test_physics_convergence.py`: short runs covering the first impact(s)
(pulse at 80 km/h, step-up at 50 and 20 km/h) against 4 elements per bay at dt/4 with the fine step
throughout, within 1 % (peak) and 0.5 % (PPV).
"""
    (ROOT / "docs" / "convergence.md").write_text(text)


if __name__ == "__main__":
    raise SystemExit(main())
