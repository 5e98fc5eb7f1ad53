"""Parametric studies of the hybrid prediction: speeds × defect sizes × receivers.

Seed 001 table 1 (PPV per speed per site, step-up joint 1 mm, 20–80 km/h) and fig. 8 (PPV and
VdB against the defect size at 50 km/h) are studies of this kind. The forces of one passage do
not depend on the receiver nor on the site, so each (speed, height) is simulated once and
convolved with every receiver's mobility at every site; each task (one passage, all its sites)
runs in a worker process of this machine, or on a Dask cluster (``scheduler``).
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import os
import sys

import numpy as np

from railvib.prediction.mobility import Mobility
from railvib.progress import progress_line

#: the rate the predicted velocity is evaluated at (DIN 45669-1 chain: fs ≥ 1 kHz within 1 %)
STUDY_RATE_HZ = 2048.0


@dataclasses.dataclass(frozen=True)
class Case:
    """One simulated passage: vehicle, track, defect type, height [m], length [m], speed [m/s]."""
    vehicle: str
    track: str
    defect_type: str
    height_m: float
    length_m: float
    speed_m_s: float


def parse_grid(text: str, option: str) -> list[float]:
    """'20:80:10' (start:stop:step, stop included) or '0.5,1,2' → values; error names the option."""
    try:
        if ":" in text:
            a, b, s = (float(x) for x in text.split(":"))
        else:
            vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{option}: expected start:stop:step or a comma list of numbers, got {text!r}") from None
    if ":" in text:
        if not s > 0:
            raise ValueError(f"{option}: the step of {text!r} must be > 0")
        if b < a:
            raise ValueError(f"{option}: the stop of {text!r} is below its start")
        vals = [a + i * s for i in range(int(math.floor((b - a) / s + 1e-9)) + 1)]
    if not vals:
        raise ValueError(f"{option}: no grid points in {text!r}")
    bad = [v for v in vals if not (math.isfinite(v) and v > 0)]
    if bad:
        raise ValueError(f"{option}: every grid point must be > 0, got {bad[0]:g} in {text!r}")
    return vals


def simulate_case(case: Case):
    """Run one passage (in a worker process); returns (case, time_s, total dynamic force [N], fs)."""
    from railvib.physics import Defect, simulate_passage
    res = simulate_passage(case.vehicle, case.track, Defect(case.defect_type, case.height_m, case.length_m),
                           case.speed_m_s)
    return case, res


def receiver_metrics(mob: Mobility, res, receivers=None) -> dict:
    """Predicted velocity metrics of one passage at every receiver of ``mob``:
    {receiver: {ppv_mm_s, vdb, kb_fmax, dominant_frequency_hz}} and the velocities."""
    from railvib.signal.meter import analyze_record
    t, v, fs = _predict(res, mob)
    names = list(mob.receivers)
    rows = analyze_record(v, fs, channels=names)
    out = {}
    for i, name in enumerate(names):
        if receivers and name not in receivers:
            continue
        r = rows[name]
        out[name] = {"ppv_mm_s": r.ppv_mm_s, "vdb": r.vdb_max, "kb_fmax": r.kb_fmax,
                     "dominant_frequency_hz": r.dominant_frequency_hz}
    return out, t, v


def _predict(res, mob):
    """(time [s], velocity [n_receivers, n] [m/s], rate [Hz]) of a passage at every receiver."""
    from railvib.prediction.predict import predict_passage
    t, v = predict_passage(res, mob, fs_out=STUDY_RATE_HZ)
    return t, v, STUDY_RATE_HZ


#: the mobilities of the study, set once in each worker process (not sent with every task)
_MOBS: dict = {}


#: the interval's columns of a study row (when it has an interval)
INTERVAL_KEYS = ("ppv_mm_s_low", "ppv_mm_s_high", "kb_fmax_low", "kb_fmax_high", "vdb_low", "vdb_high", "largest_source")

#: the interval settings of the study, set once in each worker process: (samples, confidence, seed)
_INTERVAL: tuple = (0, 0.9, 0)


def _set_worker(mobs: dict, interval: tuple) -> None:
    global _MOBS, _INTERVAL
    _MOBS, _INTERVAL = mobs, interval


def case_rows(case: Case, mobs: dict | None = None, interval: tuple | None = None, ensemble_workers: int = 1) -> list[dict]:
    """Simulate one case and evaluate it at every receiver of every site of ``mobs``
    ({site name or None: mobility}, default the worker's); rows as :func:`run_study`'s. With
    ``interval`` (samples, confidence, seed) and samples > 0 each row also holds the interval's
    bounds (railvib.prediction.uncertainty: every assumed vehicle/track value, the Hertz constant
    and the mobility's random error drawn): ppv_mm_s_low/high, kb_fmax_low/high, vdb_low/high,
    largest_source."""
    samples, confidence, seed = _INTERVAL if interval is None else interval
    ens = None
    if samples:
        from railvib.physics import Defect
        from railvib.prediction import uncertainty as unc
        pi = unc.PassageInputs(case.vehicle, case.track, Defect(case.defect_type, case.height_m, case.length_m),
                               case.speed_m_s)
        ens = unc.force_ensemble(pi, samples, seed, STUDY_RATE_HZ, workers=ensemble_workers)
        res = ens.nominal
    else:
        _, res = simulate_case(case)
    rows = []
    for site, mob in (_MOBS if mobs is None else mobs).items():
        metrics, _, _ = receiver_metrics(mob, res)
        iv = unc.propagate(ens, mob, confidence, seed=seed + 1) if ens is not None else None
        for name, m in metrics.items():
            row = {"defect_type": case.defect_type, "speed_kmh": round(case.speed_m_s * 3.6, 6),
                   "height_mm": round(case.height_m * 1e3, 6), "receiver": name, **m}
            if iv is not None:
                (row["ppv_mm_s_low"], row["ppv_mm_s_high"]) = iv.bounds(name, "ppv_mm_s")
                (row["kb_fmax_low"], row["kb_fmax_high"]) = iv.bounds(name, "kb_fmax")
                (row["vdb_low"], row["vdb_high"]) = iv.bounds(name, "vdb_max")
                row["largest_source"] = iv.largest_source(name)
            if site is not None:
                row = {"site": site, **row}
            rows.append(row)
    return rows


def run_study(cases: list[Case], mob, workers: int | None = None, progress="stderr",
              scheduler=None, samples: int = 0, confidence: float = 0.9, seed: int = 0) -> list[dict]:
    """Simulate every case once and evaluate it at every receiver of ``mob`` (a Mobility, or
    {site name: mobility} for several sites sharing the forces); rows {[site,] speed_kmh,
    height_mm, defect_type, receiver, ppv_mm_s, vdb, kb_fmax, dominant_frequency_hz}, sorted by
    site (in the order given), defect type, height, speed and receiver.

    ``workers`` processes (default one per core; 1: this process), or every case a task on the
    Dask cluster of ``scheduler`` (a ``tcp://HOST:PORT`` address or a dask.distributed Client):
    the same rows either way. ``samples`` > 0: every row with its ``confidence`` interval
    (:func:`case_rows`; ``samples`` passages per case, cached per case)."""
    if not cases:
        raise ValueError("the study grid has no points")
    mobs = dict(mob) if isinstance(mob, dict) else {None: mob}
    if not mobs:
        raise ValueError("the study has no sites")
    interval = (int(samples), float(confidence), int(seed))
    rows = []
    done = 0
    client = own = None
    if scheduler is not None:
        from railvib.archive import _client
        client, own = _client(scheduler)  # before any output: a wrong address is a one-line error
    progress_line(0, len(cases), progress)

    def collect(case_out):
        nonlocal done
        rows.extend(case_out)
        done += 1
        progress_line(done, len(cases), progress)

    if client is not None:
        try:
            shared = client.scatter(mobs, broadcast=True)  # sent to each worker once
            for fut in client.map(case_rows, cases, mobs=shared, interval=interval, pure=False):
                collect(fut.result())
        finally:
            if own:
                client.close()
    else:
        workers = workers or os.cpu_count() or 1
        if workers == 1 or len(cases) == 1:
            for c in cases:
                collect(case_rows(c, mobs, interval, ensemble_workers=workers))
        else:
            with cf.ProcessPoolExecutor(max_workers=min(workers, len(cases)), initializer=_set_worker,
                                        initargs=(mobs, interval)) as ex:
                for fut in cf.as_completed([ex.submit(case_rows, c) for c in cases]):
                    collect(fut.result())
    site_order = {n: i for i, n in enumerate(mobs)}
    order = {(site, n): i for site, m in mobs.items() for i, n in enumerate(m.receivers)}
    rows.sort(key=lambda r: (site_order[r.get("site")], r["defect_type"], r["height_mm"], r["speed_kmh"],
                             order[(r.get("site"), r["receiver"])]))
    return rows


def pivot(rows: list[dict], key: str = "ppv_mm_s", defect_type=None, height_mm=None):
    """Table 1 layout: {receiver: {speed_kmh: value}} for one defect type and height."""
    out: dict = {}
    for r in rows:
        if (defect_type is None or r["defect_type"] == defect_type) and (height_mm is None or r["height_mm"] == height_mm):
            out.setdefault(r["receiver"], {})[r["speed_kmh"]] = r[key]
    return out


DEFAULT_SITE = "seed001_like"


def site_paths(text: str) -> list:
    """The site files of ``--site``: one name or path, a comma list, or a folder of *.yaml."""
    import pathlib
    from railvib.config import ConfigError, config_path
    p = pathlib.Path(text)
    if "," not in text and p.is_dir():
        files = sorted(p.glob("*.yaml")) + sorted(p.glob("*.yml"))
        if not files:
            raise ValueError(f"--site {text}: the folder has no site files (*.yaml)")
        return files
    out = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            raise ValueError(f"--site {text!r}: an empty name in the comma list")
        path = config_path("sites", item)
        if not pathlib.Path(path).is_file():
            raise ConfigError(path, "site", "an existing site file", item, has_got=True)
        out.append(pathlib.Path(path))
    return out


def _load_mobility(args):
    """(Mobility, source) for one site or --mobility; ({site: mobility}, source) for several."""
    from railvib.prediction.mobility import load_mobility
    from railvib.prediction.site import load_site
    if args.mobility:
        return load_mobility(args.mobility), f"mobility {args.mobility}"
    paths = site_paths(args.site or DEFAULT_SITE)
    sites = [load_site(p) for p in paths]
    if len(sites) == 1:
        return sites[0].prediction_mobility, f"site {sites[0].name} ({paths[0]})"
    mobs, where = {}, {}
    for p, st in zip(paths, sites):
        if st.name in mobs:
            raise ValueError(f"--site: {p} and {where[st.name]} are both site {st.name!r}: expected distinct names")
        mobs[st.name], where[st.name] = st.prediction_mobility, p
    return mobs, f"{len(sites)} sites ({', '.join(mobs)})"


def write_outputs(rows: list[dict], out_dir, title: str = "") -> list:
    """study.csv (all rows), table.csv (seed 001 table 1 layout, PPV [mm/s] receiver × speed per
    height) and study.png (PPV against speed per receiver; PPV and VdB against height)."""
    import csv
    import pathlib
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    keys = ["defect_type", "height_mm", "speed_kmh", "receiver", "ppv_mm_s", "vdb", "kb_fmax", "dominant_frequency_hz"]
    keys += [k for k in INTERVAL_KEYS if rows and k in rows[0]]
    with open(out / "study.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in keys})
    speeds = sorted({r["speed_kmh"] for r in rows})
    heights = sorted({r["height_mm"] for r in rows})
    receivers = list(dict.fromkeys(r["receiver"] for r in rows))
    with open(out / "table.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["height_mm", "receiver"] + [f"ppv_mm_s_at_{s:g}_kmh" for s in speeds])
        for h in heights:
            tab = pivot(rows, "ppv_mm_s", height_mm=h)
            for name in receivers:
                w.writerow([f"{h:g}", name] + [f"{tab[name].get(s, float('nan')):.4g}" for s in speeds])
    from railvib.plots import _plt
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    styles = ["o-", "s--", "^:", "d-.", "v-"]
    for i, name in enumerate(receivers):
        for j, h in enumerate(heights):
            tab = pivot(rows, "ppv_mm_s", height_mm=h)[name]
            ax[0].plot(speeds, [tab[s] for s in speeds], styles[j % len(styles)], color=f"C{i}",
                       label=f"{name}, {h:g} mm")
            if "ppv_mm_s_low" in rows[0]:  # the interval as a band
                lo = pivot(rows, "ppv_mm_s_low", height_mm=h)[name]
                hi = pivot(rows, "ppv_mm_s_high", height_mm=h)[name]
                ax[0].fill_between(speeds, [lo[s] for s in speeds], [hi[s] for s in speeds], color=f"C{i}", alpha=0.15,
                                   linewidth=0)
    ax[0].set_xlabel("speed [km/h]")
    ax[0].set_ylabel("PPV [mm/s]")
    ax[0].set_yscale("log")
    ax[0].set_title("PPV against speed (seed 001 table 1)" + (", shaded: the interval" if "ppv_mm_s_low" in rows[0] else ""))
    ax[0].legend(fontsize=7)
    for i, name in enumerate(receivers):
        for j, s in enumerate(speeds[:: max(1, len(speeds) // 3)]):
            ppv = [next(r["ppv_mm_s"] for r in rows if r["receiver"] == name and r["height_mm"] == h and r["speed_kmh"] == s)
                   for h in heights]
            vdb = [next(r["vdb"] for r in rows if r["receiver"] == name and r["height_mm"] == h and r["speed_kmh"] == s)
                   for h in heights]
            ax[1].plot(heights, ppv, styles[j % len(styles)], color=f"C{i}", label=f"{name}, {s:g} km/h")
            ax[2].plot(heights, vdb, styles[j % len(styles)], color=f"C{i}", label=f"{name}, {s:g} km/h")
    ax[1].set_xlabel("defect height [mm]")
    ax[1].set_ylabel("PPV [mm/s]")
    ax[1].set_title("PPV against defect size (seed 001 fig. 8)")
    ax[2].set_xlabel("defect height [mm]")
    ax[2].set_ylabel("VdB [dB re 1 µin/s]")
    ax[2].set_title("VdB against defect size")
    ax[2].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "study.png", dpi=110)
    plt.close(fig)
    return [out / "study.csv", out / "table.csv", out / "study.png"]
