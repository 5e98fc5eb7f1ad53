"""The ingredient study of docs/validation.md: which part of the model sets the seeds' speed
trend, spectrum and level. Run: ./run python docs/validation_study.py [--quick]

Every ingredient is varied alone from the shipped model (config/vehicles/t2006.yaml,
config/tracks/ballasted.yaml) within physically sound bounds; each row gives, for the 1 mm
step-up (seed 001 table 1) at the foundation receiver (6.9 m) of the seed-like site
(config/sites/seed001_like.yaml): PPV at 20 and 80 km/h and their ratio (seed: 2.3–4.8), the
peak of the velocity spectrum at 40 km/h (seed 002 fig. 5: 10–30 Hz, ~16 Hz), and the PPV of the
1 mm × 5 mm pulse at 30 km/h (seed 001 fig. 7: ≤ 5 mm/s at building foundations).
"""
from __future__ import annotations

import dataclasses as dc
import json
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from railvib.physics import Defect, load_vehicle, simulate_passage  # noqa: E402
from railvib.physics.track import load_track  # noqa: E402
from railvib.prediction.site import load_site  # noqa: E402
from railvib.prediction.predict import predict_velocity  # noqa: E402
from railvib.prediction.study import _predict  # noqa: E402
from railvib.signal.meter import analyze_record, spectrum_dominant_frequency  # noqa: E402

SITE = ROOT / "config" / "sites" / "seed001_like.yaml"
RECEIVER = "foundation/z"


def velocity(res, mob, receiver=RECEIVER, alias_rate_hz=None):
    """Predicted velocity [m/s] at one receiver (the core's pipeline: M × DFT(Σ F_dyn))."""
    if not alias_rate_hz:  # the core pipeline at the study rate (anti-aliased resampling)
        _, v, fs = _predict(res, mob)
        return v[mob.receivers.index(receiver)], fs
    # the force sampled by picking samples, without an anti-alias filter (the seeds' hypothesis)
    dyn = res.total_dynamic_force_n()
    t = np.arange(0, res.time_s[-1], 1 / alias_rate_hz)
    dyn = dyn[np.minimum(np.searchsorted(res.time_s, t), dyn.size - 1)]
    v = predict_velocity(mob, dyn, alias_rate_hz, static_n=0.0)
    return v[mob.receivers.index(receiver)], alias_rate_hz


def metrics(v, fs):
    r = analyze_record(v, fs)["ch0"]
    return r.ppv_mm_s, r.vdb_max, r.kb_fmax


def spectral_peak(v, fs):
    return spectrum_dominant_frequency(v, fs, 5.0, 100.0, pad_s=1.0)


def no_rubber(v):
    return dc.replace(v, wheelsets=tuple(dc.replace(w, mass_kg=w.mass_kg + w.resilient.tyre_mass_kg, resilient=None)
                                         for w in v.wheelsets))


def rubber(v, f):
    return dc.replace(v, wheelsets=tuple(dc.replace(w, resilient=dc.replace(w.resilient, stiffness_n_m=w.resilient.stiffness_n_m * f))
                                         for w in v.wheelsets))


def unsprung(v, kg_per_axle):
    return dc.replace(v, wheelsets=tuple(dc.replace(w, mass_kg=kg_per_axle) for w in v.wheelsets))


def susp(v, prefix, fk=1.0, fc=1.0):
    return dc.replace(v, suspensions=tuple(dc.replace(s, stiffness_n_m=s.stiffness_n_m * fk, damping_n_s_m=s.damping_n_s_m * fc)
                                           if s.name.startswith(prefix) else s for s in v.suspensions))


def bogie_pitch(v, f):
    return dc.replace(v, bodies=tuple(dc.replace(b, pitch_inertia_kg_m2=b.pitch_inertia_kg_m2 * f) if b.name.startswith("bogie") else b
                                      for b in v.bodies))


def found(t, **kw):
    return dc.replace(t, foundation=dc.replace(t.foundation, **kw))


def ingredients(v0, t0):
    """(label, vehicle, track, alias_rate_hz): one change at a time from the shipped model."""
    f0 = t0.foundation
    return [
        ("shipped model", v0, t0, None),
        ("foundation damping: Zhai's 31 kN s/m (was the default before)", v0, found(t0, damping_n_s_m=3.115e4), None),
        ("foundation damping x2", v0, found(t0, damping_n_s_m=f0.damping_n_s_m * 2), None),
        ("foundation stiffness /2 (softer subgrade)", v0, found(t0, stiffness_n_m=f0.stiffness_n_m / 2), None),
        ("no CLM foundation (sleepers on ballast springs)", v0, dc.replace(t0, foundation=None), None),
        ("railpad stiffness /3 (soft pad, 50 MN/m)", v0, dc.replace(t0, pad_stiffness_n_m=t0.pad_stiffness_n_m / 3), None),
        ("rigid wheels (no rubber layer)", no_rubber(v0), t0, None),
        ("rubber layer stiffness /3", rubber(v0, 1 / 3), t0, None),
        ("unsprung 500 kg per axle (unmotored wheels)", unsprung(v0, 500.0), t0, None),
        ("primary stiffness x2", susp(v0, "primary", 2.0), t0, None),
        ("primary stiffness /2", susp(v0, "primary", 0.5), t0, None),
        ("primary damping x4", susp(v0, "primary", 1.0, 4.0), t0, None),
        ("secondary stiffness x2", susp(v0, "secondary", 2.0), t0, None),
        ("bogie pitch inertia x3 (bounce and pitch apart)", bogie_pitch(v0, 3.0), t0, None),
        ("stiff track (pads and ballast x10, no foundation) + rigid wheels: a near-rigid interface",
         no_rubber(v0), dc.replace(t0, pad_stiffness_n_m=t0.pad_stiffness_n_m * 10,
                                   ballast_stiffness_n_m=t0.ballast_stiffness_n_m * 10, foundation=None), None),
        ("force sampled at 1 kHz without anti-alias filter", v0, t0, 1000.0),
        ("force sampled at 500 Hz without anti-alias filter", v0, t0, 500.0),
    ]


def run_ingredient(args):
    label, veh, trk, alias = args
    mob = load_site(SITE).mobility
    out = {"label": label}
    for kmh in (20, 40, 80):
        res = simulate_passage(veh, trk, Defect("step_up", 1e-3), kmh / 3.6)
        v, fs = velocity(res, mob, alias_rate_hz=alias)
        out[f"ppv_{kmh}"] = metrics(v, fs)[0]
        if kmh == 40:
            out["peak_hz_40"] = spectral_peak(v, fs)
    res = simulate_passage(veh, trk, Defect("pulse", 1e-3, 5e-3), 30 / 3.6)
    v, fs = velocity(res, mob, alias_rate_hz=alias)
    out["pulse30"] = metrics(v, fs)[0]
    out["ratio"] = out["ppv_80"] / out["ppv_20"]
    return out



# seed 001 table 1: PPV [mm/s] at 20..80 km/h, T2006, step-up 1 mm (the sites nearest to our receivers)
SEED_TABLE_1 = {
    "track_edge/z": ("site 2 (2.7 m)", [1.17, 1.34, 2.22, 2.97, 1.92, 4.43, 4.23]),
    "sidewalk/z": ("site 8 (4.8 m)", [0.38, 0.49, 0.66, 0.46, 0.57, 0.63, 0.89]),
    "foundation/z": ("site 6 (6.9 m)", [0.31, 0.45, 0.71, 0.95, 0.59, 1.46, 1.41]),
    "building_13m/z": ("site 1 (13 m)", [0.29, 0.37, 0.63, 0.85, 0.58, 1.36, 1.39]),
}
SPEEDS = [20, 30, 40, 50, 60, 70, 80]
FIG = ROOT / "docs" / "figures"


def _plt():
    from railvib.plots import _plt as p
    return p()


def table_1(mob):
    from railvib.prediction.study import Case, run_study, pivot
    cases = [Case("t2006", "ballasted", "step_up", 1e-3, 5e-3, s / 3.6) for s in SPEEDS]
    rows = run_study(cases, mob, progress=None)
    tab = pivot(rows, "ppv_mm_s")
    lines = ["| receiver | seed site | " + " | ".join(f"{s} km/h" for s in SPEEDS) + " | ratio 80/20 |",
             "|---|---|" + "---|" * (len(SPEEDS) + 1)]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (name, (label, seed)) in enumerate(SEED_TABLE_1.items()):
        ours = [tab[name][float(s)] for s in SPEEDS]
        lines.append(f"| {name} ours | | " + " | ".join(f"{x:.2f}" for x in ours) + f" | **{ours[-1] / ours[0]:.2f}** |")
        lines.append(f"| | {label} | " + " | ".join(f"{x:.2f}" for x in seed) + f" | {seed[-1] / seed[0]:.2f} |")
        c = f"C{i}"
        ax.plot(SPEEDS, ours, "o-", color=c, label=f"ours {name}")
        ax.plot(SPEEDS, seed, "s--", color=c, alpha=0.6, label=f"seed {label}")
    ax.set_yscale("log")
    ax.set_xlabel("speed [km/h]")
    ax.set_ylabel("PPV [mm/s]")
    ax.set_title("Step-up 1 mm, T2006: ours (solid) vs seed 001 table 1 (dashed)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(FIG / "table1_speed.png", dpi=100)
    plt.close(fig)
    return "\n".join(lines), tab


def fig5_spectrum(mob):
    res = simulate_passage("t2006", "ballasted", Defect("step_up", 1e-3), 40 / 3.6)
    v, fs = velocity(res, mob)
    n = 1 << 20
    spec = np.abs(np.fft.rfft(v, n)) / fs
    f = np.fft.rfftfreq(n, 1 / fs)
    band = (f > 5) & (f < 100)
    e = spec ** 2
    share = e[(f >= 10) & (f < 30)].sum() / e[band].sum()
    peak = spectral_peak(v, fs)
    dyn = res.total_dynamic_force_n()
    fs_f = res.sample_rate_hz
    fspec = np.abs(np.fft.rfft(dyn, 1 << 22)) / fs_f
    ff = np.fft.rfftfreq(1 << 22, 1 / fs_f)
    fband = (ff > 5) & (ff < 100)
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(8, 8))
    ax[0].plot(np.arange(v.size) / fs, v * 1e3)
    ax[0].set_xlabel("time [s]")
    ax[0].set_ylabel("v [mm/s]")
    ax[0].set_title("Foundation (6.9 m), T2006 at 40 km/h over a 1 mm step-up (seed 002 fig. 5)")
    ax[1].plot(f[band], spec[band] * 1e3)
    ax[1].axvspan(10, 30, color="0.9", label="seed: 10–30 Hz, peak ~16 Hz")
    ax[1].set_xlabel("frequency [Hz]")
    ax[1].set_ylabel("|V| [mm/s/Hz]")
    ax[1].legend()
    ax[2].plot(ff[fband], fspec[fband] / 1e3)
    ax[2].set_xlabel("frequency [Hz]")
    ax[2].set_ylabel("|Σ F_dyn| [kN/Hz]")
    fig.tight_layout()
    fig.savefig(FIG / "fig5_spectrum_40kmh.png", dpi=100)
    plt.close(fig)
    return peak, share


def fig6_types(mob):
    kinds = [("ramp", 0.05), ("step_up", 5e-3), ("step_down", 5e-3), ("pulse", 5e-3), ("negative_pulse", 5e-3)]
    plt = _plt()
    fig, ax = plt.subplots(len(kinds), 1, figsize=(8, 9), sharex=True)
    out = {}
    for a, (kind, length) in zip(ax, kinds):
        res = simulate_passage("t2006", "ballasted", Defect(kind, 1e-3, length), 30 / 3.6)
        v, fs = velocity(res, mob, "building_13m/z")
        p, vdb, _ = metrics(v, fs)
        out[kind] = (p, vdb)
        a.plot(np.arange(v.size) / fs, v * 1e3)
        a.set_ylabel("mm/s")
        a.set_title(f"{kind}: PPV {p:.3f} mm/s", fontsize=9)
    ax[-1].set_xlabel("time [s]")
    fig.suptitle("13 m receiver, T2006 at 30 km/h, h = 1 mm (seed 001 fig. 6)")
    fig.tight_layout()
    fig.savefig(FIG / "fig6_defect_types.png", dpi=100)
    plt.close(fig)
    return out


def fig7_pulse(mob):
    res = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3), 30 / 3.6)
    return {name: metrics(*velocity(res, mob, name))[0] for name in mob.receivers}


def fig8_sizes(mob):
    heights = [0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
    out = {}
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for kind in ("step_up", "step_down"):
        vals = []
        for h in heights:
            res = simulate_passage("t2006", "ballasted", Defect(kind, h * 1e-3), 50 / 3.6)
            vals.append(metrics(*velocity(res, mob, "building_13m/z"))[:2])
        out[kind] = vals
        ax[0].plot(heights, [x[0] for x in vals], "o-", label=kind)
        ax[1].plot(heights, [x[1] for x in vals], "o-", label=kind)
    ax[0].set_xlabel("height [mm]")
    ax[0].set_ylabel("PPV [mm/s]")
    ax[1].set_xlabel("height [mm]")
    ax[1].set_ylabel("VdB [dB re 1 µin/s]")
    ax[0].legend()
    fig.suptitle("13 m receiver, T2006 at 50 km/h (seed 001 fig. 8)")
    fig.tight_layout()
    fig.savefig(FIG / "fig8_defect_size.png", dpi=100)
    plt.close(fig)
    return heights, out


def main(argv=None):
    import concurrent.futures as cf
    FIG.mkdir(parents=True, exist_ok=True)
    mob = load_site(SITE).mobility
    v0, t0 = load_vehicle("t2006"), load_track("ballasted")
    with cf.ProcessPoolExecutor() as ex:
        ingr = list(ex.map(run_ingredient, ingredients(v0, t0)))
    t1, _ = table_1(mob)
    peak, share = fig5_spectrum(mob)
    types = fig6_types(mob)
    pulse = fig7_pulse(mob)
    heights, sizes = fig8_sizes(mob)
    ing = ["| ingredient (one change from the shipped model) | PPV 20 km/h | PPV 80 km/h | ratio 80/20 (seed 2.3–4.8) "
           "| spectrum peak at 40 km/h [Hz] (seed 10–30, ~16) | pulse at 30 km/h, PPV (seed ≤ 5) |",
           "|---|---|---|---|---|---|"]
    for r in ingr:
        ing.append(f"| {r['label']} | {r['ppv_20']:.2f} | {r['ppv_80']:.2f} | {r['ratio']:.2f} | {r['peak_hz_40']:.1f} "
                   f"| {r['pulse30']:.2f} |")
    typ = "\n".join(f"| {k} | {p:.3g} | {vdb:.1f} |" for k, (p, vdb) in types.items())
    siz = "\n".join(f"| {h:g} | {sizes['step_up'][i][0]:.3f} | {sizes['step_up'][i][1]:.1f} | "
                    f"{sizes['step_down'][i][0]:.3f} | {sizes['step_down'][i][1]:.1f} |" for i, h in enumerate(heights))
    pul = "\n".join(f"| {k} | {p:.2f} |" for k, p in pulse.items())
    others = [p for k, (p, _v) in types.items() if k != "negative_pulse"]
    neg_ratio = min(others) / types["negative_pulse"][0] if types["negative_pulse"][0] > 0 else float("inf")
    ramp_sd = f"ramp {types['ramp'][0]:.3f}, step-down {types['step_down'][0]:.3f} mm/s"
    text = (ROOT / "docs" / "validation.template.md").read_text()
    text = (text.replace("{{INGREDIENTS}}", "\n".join(ing)).replace("{{TABLE1}}", t1)
            .replace("{{FIG5_PEAK}}", f"{peak:.1f}").replace("{{FIG5_SHARE}}", f"{100 * share:.0f}")
            .replace("{{TYPES}}", typ).replace("{{SIZES}}", siz).replace("{{PULSE}}", pul)
            .replace("{{NEG_RATIO}}", f"{neg_ratio:.0f}").replace("{{RAMP_STEPDOWN}}", ramp_sd))
    (ROOT / "docs" / "validation.md").write_text(text)
    (FIG / "ingredients.json").write_text(json.dumps(ingr, indent=1))
    print("wrote docs/validation.md and docs/figures/*.png")


if __name__ == "__main__":
    main()
