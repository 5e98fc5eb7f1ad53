"""The interval of a predicted PPV, KB_Fmax, VdB and DIN 4150-3 utilisation (Monte Carlo).

What is uncertain, and how each input is drawn:

* **every assumed vehicle and track value**: one variable per ``provenance`` key of the
  vehicle and track files (railvib/physics/provenance.py), so that one assumption moves every
  field it covers together (``wheelsets[*].mass_kg`` sets all wheelsets' mass to the same
  draw); a ``range: [lo, hi]`` is drawn uniformly, a ``factor: [lo, hi]`` log-uniformly (a
  factor 0.5–2 is as likely to halve as to double). Sourced values are taken as exact;
* **the Hertz constant**: Zhai's K_H (or the vehicle's own) × a factor drawn log-uniformly in
  :data:`HERTZ_FACTOR` (assumed: K_H ∝ √R_e E*, and the effective radius of a worn tread on a
  grooved rail's head is not known to better than a factor 2, which moves K_H by ±40 %);
* **the speed** where it is uncertain (a passage's estimate from its axle impacts): normal,
  the given standard deviation;
* **the defect height** where it is known as an interval (inverted from a measured passage):
  uniform in the interval;
* **the mobility**: every frequency line of every receiver independently, |M| × (1 + ε z₁) and
  its phase + ε z₂ [rad], z normal and ε the line's random error of |H1|
  (``Mobility.magnitude_random_error``; Bendat & Piersol 2010 eqs. 9.90 and 9.91: the phase's
  standard deviation in radians equals ε to first order).

The samples are a Latin hypercube over the inputs (scipy.stats.qmc), each a full passage of
railvib.physics, so the interval holds the non-linear contact as it is. The interval is Wilks'
distribution-free one (:func:`order_bounds`: it holds a next draw with probability ≥ the
``confidence``, or says what it reaches with too few draws); ``largest_source`` is the input whose
draws have the largest squared Spearman rank correlation with the receiver's PPV (the
mobility's "draw" is the PPV of the nominal forces through the sampled mobility).

The forces of every sample depend on (vehicle, track, defect, speed, the inputs' ranges,
samples, seed, output rate) only: :func:`force_ensemble` keeps them in a cache (the folder of
``RAILVIB_CACHE_DIR``, default ``~/.cache/railvib/forces``), keyed also by the source of
railvib.physics, so repeated predictions and studies reuse them.
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import math
import os
import pathlib
import zlib

import numpy as np
from scipy import stats
from scipy.stats import qmc

from railvib.physics import Defect, Track, Vehicle, simulate_passage
from railvib.physics.draws import HERTZ_FACTOR, LABELS, UncertainInput, apply, model_inputs  # noqa: F401
from railvib.prediction.mobility import Mobility
from railvib.prediction.predict import ForceRecord, RailMobilities, force_record, predict_passage
from railvib.progress import progress_line

DEFAULT_CONFIDENCE = 0.9
DEFAULT_SAMPLES = 96


@dataclasses.dataclass
class PassageInputs:
    """A passage to predict and what is uncertain about it.

    vehicle, track: Vehicle / Track (or their names); defect: the nominal Defect; speed_m_s
    [m/s]; speed_sd_m_s [m/s]: the speed's standard deviation (0: known); height_range_m
    (low, high) [m]: the defect height's interval (None: as the defect says); model: False to
    take the vehicle and track values as exact (only the mobility and the above drawn)."""
    vehicle: object
    track: object
    defect: Defect
    speed_m_s: float
    speed_sd_m_s: float = 0.0
    height_range_m: tuple | None = None
    model: bool = True

    def __post_init__(self):
        from railvib.physics import load_track, load_vehicle
        if not isinstance(self.vehicle, Vehicle):
            self.vehicle = load_vehicle(self.vehicle)
        if not isinstance(self.track, Track):
            self.track = load_track(self.track)
        if not (math.isfinite(self.speed_sd_m_s) and self.speed_sd_m_s >= 0):
            raise ValueError(f"the speed's standard deviation must be >= 0 m/s, got {self.speed_sd_m_s!r}")
        if self.height_range_m is not None:
            lo, hi = (float(x) for x in self.height_range_m)
            if not (0 < lo <= hi <= 0.05):
                raise ValueError(f"defect height interval must be within (0, 50 mm], low <= high; got "
                                 f"{lo * 1e3:g}–{hi * 1e3:g} mm")
            self.height_range_m = (lo, hi)

    def inputs(self) -> list[UncertainInput]:
        out = model_inputs(self.vehicle, self.track) if self.model else []
        if self.speed_sd_m_s > 0:
            out.append(UncertainInput("speed", "speed", "speed", (("speed_m_s", self.speed_m_s, self.speed_sd_m_s),),
                                      "normal"))
        if self.height_range_m is not None and self.height_range_m[1] > self.height_range_m[0]:
            out.append(UncertainInput("defect", "height", "defect height", (("height_m", *self.height_range_m),),
                                      "uniform"))
        return out


@dataclasses.dataclass
class ForceEnsemble:
    """The forces of every sample: ``u`` [n, k] the unit draws of ``inputs``; ``total`` [n, m] the
    total dynamic force [N] over every contact (ForceRecord.total_dynamic_force_n: what a one-rail
    mobility taken for both rails multiplies), ``left``/``right`` [n, m] each rail's
    (ForceRecord.rail_dynamic_force_n: what each rail's mobility multiplies), on the grid
    t0_s + i / fs_hz; ``nominal``: the ForceRecord of the nominal passage at fs_hz."""
    inputs: list
    u: np.ndarray
    total: np.ndarray
    left: np.ndarray
    right: np.ndarray
    t0_s: float
    fs_hz: float
    nominal: ForceRecord
    from_cache: bool = False


#: the cache files' layout (u, total, left, right): a new layout is a new key
CACHE_FORMAT = "2"


def _physics_digest() -> str:
    root = pathlib.Path(__file__).resolve().parents[1] / "physics"
    h = hashlib.sha256()
    for p in sorted(root.glob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> pathlib.Path:
    """Where force ensembles are kept: $RAILVIB_CACHE_DIR/forces, default ~/.cache/railvib/forces."""
    base = os.environ.get("RAILVIB_CACHE_DIR")
    return (pathlib.Path(base) if base else pathlib.Path.home() / ".cache" / "railvib") / "forces"


def _key(pi: PassageInputs, inputs, samples: int, seed: int, fs_hz: float) -> str:
    h = hashlib.sha256()
    for part in (repr(pi.vehicle), repr(pi.track), repr(pi.defect), repr(float(pi.speed_m_s)),
                 repr([i.as_dict() for i in inputs]), repr((samples, seed, float(fs_hz))), _physics_digest(),
                 CACHE_FORMAT):
        h.update(part.encode())
    return h.hexdigest()[:24]


def _sample_forces(args):
    """One sample (in a worker): (index, total, left, right) at fs_hz."""
    i, vehicle, track, defect, speed, fs_hz, n = args
    rec = force_record(simulate_passage(vehicle, track, defect, speed), fs_hz)
    return (i, _fit(rec.total_dynamic_force_n(), n), _fit(rec.rail_dynamic_force_n("left"), n),
            _fit(rec.rail_dynamic_force_n("right"), n))


def _fit(x, n):
    """x cut or zero-padded to n samples (a sample at another speed lasts longer or shorter)."""
    out = np.zeros(n)
    m = min(n, x.size)
    out[:m] = x[:m]
    return out


def force_ensemble(pi: PassageInputs, samples: int = DEFAULT_SAMPLES, seed: int = 0, fs_hz: float = 2048.0,
                   workers: int | None = None, progress=None, use_cache: bool = True, executor=None) -> ForceEnsemble:
    """Simulate the nominal passage and ``samples`` draws of its inputs (Latin hypercube, ``seed``),
    their forces at ``fs_hz`` [Hz]; from the cache when this ensemble was computed before. Every
    sample's forces lie on the nominal passage's grid, extended by half its length so that a
    slower draw is not cut. ``executor``: a concurrent.futures executor of the caller's to run the
    samples on (a node keeps one process of its own), instead of ``workers`` new processes."""
    if samples < 10:
        raise ValueError(f"an interval needs at least 10 samples, got {samples}")
    inputs = pi.inputs()
    nominal_res = simulate_passage(pi.vehicle, pi.track, pi.defect, pi.speed_m_s)
    nominal = force_record(nominal_res, fs_hz)
    n = int(nominal.time_s.size * 1.5)
    key = _key(pi, inputs, samples, seed, fs_hz)
    path = cache_dir() / f"{key}.npz"
    if use_cache and path.is_file():
        try:
            z = np.load(path)
            return ForceEnsemble(inputs, z["u"], z["total"], z["left"], z["right"], float(nominal.time_s[0]), fs_hz,
                                 nominal, True)
        except (OSError, ValueError, KeyError):
            pass  # a broken cache file is recomputed
    u = qmc.LatinHypercube(d=max(len(inputs), 1), seed=seed).random(samples)[:, :len(inputs)]
    tasks = []
    for i in range(samples):
        veh, trk, other = apply(pi.vehicle, pi.track, inputs, u[i])
        speed = float(np.clip(other.get("speed", pi.speed_m_s), 0.2 * pi.speed_m_s, min(100.0, 5 * pi.speed_m_s)))
        defect = pi.defect if "defect" not in other else dataclasses.replace(pi.defect, height_m=other["defect"])
        tasks.append((i, veh, trk, defect, speed, fs_hz, n))
    total, left, right = np.zeros((samples, n)), np.zeros((samples, n)), np.zeros((samples, n))
    done = 0
    progress_line(0, samples, progress, label="interval", what="samples")

    def collect(out):
        nonlocal done
        i, total[i], left[i], right[i] = out
        done += 1
        progress_line(done, samples, progress, label="interval", what="samples")

    workers = workers or os.cpu_count() or 1
    if executor is not None:
        for fut in cf.as_completed([executor.submit(_sample_forces, t) for t in tasks]):
            collect(fut.result())
    elif workers == 1:
        for t in tasks:
            collect(_sample_forces(t))
    else:
        with cf.ProcessPoolExecutor(max_workers=min(workers, samples)) as ex:
            for fut in cf.as_completed([ex.submit(_sample_forces, t) for t in tasks]):
                collect(fut.result())
    ens = ForceEnsemble(inputs, u, total, left, right, float(nominal.time_s[0]), fs_hz, nominal)
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp.npz")
            np.savez_compressed(tmp, u=u, total=total, left=left, right=right)
            tmp.replace(path)
        except OSError:
            pass  # a read-only home: no cache, the same interval
    return ens


def sampled_mobility(mob, rng: np.random.Generator):
    """A draw of a measured mobility (Mobility or RailMobilities) from its random error."""
    if isinstance(mob, RailMobilities):
        return RailMobilities(sampled_mobility(mob.left, rng), sampled_mobility(mob.right, rng))
    eps = np.asarray(mob.magnitude_random_error, dtype=float)
    eps = np.where(np.isfinite(eps), np.minimum(eps, 1.0), 1.0)
    z1 = rng.standard_normal(eps.shape)
    z2 = rng.standard_normal(eps.shape)
    values = mob.values * np.maximum(1.0 + eps * z1, 0.0) * np.exp(1j * eps * z2)
    return dataclasses.replace(mob, values=values)


def _velocities(ens: ForceEnsemble, i: int | None, mob) -> np.ndarray:
    """Velocity [n_receivers, m] of sample i (None: the nominal forces) through ``mob``."""
    if i is None:
        return predict_passage(ens.nominal, mob)[1]
    if isinstance(mob, RailMobilities):
        rec = ForceRecord(ens.t0_s + np.arange(ens.total.shape[1]) / ens.fs_hz, np.vstack([ens.left[i], ens.right[i]]),
                          ens.fs_hz, np.zeros(2), 1, ["l_left", "r_right"])
    else:
        rec = ForceRecord(ens.t0_s + np.arange(ens.total.shape[1]) / ens.fs_hz, ens.total[i:i + 1], ens.fs_hz,
                          np.zeros(1), 1, ["total"])
    return predict_passage(rec, mob)[1]


def wilks_rank(n: int, confidence: float) -> tuple[int, float]:
    """(r, achieved): the rank r = ⌊(n + 1)(1 − confidence)/2⌋ (at least 1) of Wilks' (1941)
    distribution-free interval of n draws, and the probability (n + 1 − 2r)/(n + 1) that it holds a
    next draw: ≥ confidence unless n is too small for it (16 draws at 90 %: 0.88)."""
    r = max(1, int(math.floor((n + 1) * (1 - confidence) / 2)))
    return r, (n + 1 - 2 * r) / (n + 1)


def order_bounds(x, confidence: float) -> tuple[float, float]:
    """The r-th smallest and r-th largest of the samples x (:func:`wilks_rank`). A plain quantile
    pair (np.quantile) holds a next draw less often with few samples: 0.87 instead of 0.90 with 60."""
    x = np.sort(np.asarray(x, dtype=float))
    r, _ = wilks_rank(x.size, confidence)
    return float(x[r - 1]), float(x[x.size - r])


@dataclasses.dataclass
class Interval:
    """Per receiver: the samples' metrics (``samples[name]`` a dict of arrays ppv_mm_s, kb_fmax,
    vdb_max, din4150_3_utilisation), the confidence and each input's squared rank correlation
    with the PPV (``sensitivity[name]``: {label: ρ²})."""
    confidence: float
    samples: dict
    sensitivity: dict
    inputs: list

    def bounds(self, name: str, metric: str) -> list:
        x = np.asarray(self.samples[name][metric], dtype=float)
        x = x[np.isfinite(x)]
        if not x.size:
            return [None, None]
        return list(order_bounds(x, self.confidence))

    def largest_source(self, name: str) -> str:
        """The input with the largest squared rank correlation with the PPV, or "no single input" when
        none stands out from what n draws give by chance (ρ² below max(0.25, 4/n))."""
        s = self.sensitivity[name]
        if not s:
            return "none"
        best = max(s, key=s.get)
        n = len(self.samples[name]["ppv_mm_s"])
        return best if s[best] >= max(0.25, 4.0 / n) else "no single input"

    def achieved_confidence(self, name: str) -> float:
        """The probability that the interval holds a next draw, (n + 1 − 2r)/(n + 1) (Wilks): at least
        the confidence asked for unless the draws are too few for it (16 draws at 90 %: 0.88)."""
        n = int(np.isfinite(np.asarray(self.samples[name]["ppv_mm_s"], dtype=float)).sum())
        return wilks_rank(n, self.confidence)[1]

    def as_dict(self, name: str) -> dict:
        """The ``interval`` object of railvib predict --json for one receiver."""
        s = self.sensitivity[name]
        top = sorted(s.items(), key=lambda kv: -kv[1])[:3]
        return {"confidence": self.confidence, "achieved_confidence": round(self.achieved_confidence(name), 4),
                **{m: self.bounds(name, m) for m in ("ppv_mm_s", "kb_fmax", "vdb_max", "din4150_3_utilisation")},
                "samples": int(len(self.samples[name]["ppv_mm_s"])), "largest_source": self.largest_source(name),
                "sources": {k: round(v, 3) for k, v in top}}


def propagate(ens: ForceEnsemble, mob, confidence: float = DEFAULT_CONFIDENCE, *, line: int = 2,
              location: str = "foundation", seed: int = 1, mobility_uncertain: bool = True) -> Interval:
    """The interval of every receiver of ``mob`` from the force ensemble and the mobility's random
    error (one mobility draw per sample, ``seed``)."""
    from railvib.signal.meter import analyze_record
    from railvib.standards import din4150_3
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    rng = np.random.default_rng(seed)
    names = list(mob.receivers)
    n = ens.u.shape[0]
    v_all, mob_draw = [], np.zeros((n, len(names)))
    ppv_nom = np.max(np.abs(_velocities(ens, None, mob)), axis=1)
    for i in range(n):
        m = sampled_mobility(mob, rng) if mobility_uncertain else mob
        v_all.append(_velocities(ens, i, m))
        if mobility_uncertain:  # the mobility's own effect on this sample: the nominal forces through it
            mob_draw[i] = np.max(np.abs(_velocities(ens, None, m)), axis=1) / np.where(ppv_nom > 0, ppv_nom, 1.0)
    v = np.concatenate(v_all, axis=0)
    chans = [f"{i}:{r}" for i in range(n) for r in names]
    res = analyze_record(v, ens.fs_hz, chans)
    samples, sens = {}, {}
    for j, r in enumerate(names):
        rows = [res[f"{i}:{r}"] for i in range(n)]
        ppv = np.array([x.ppv_mm_s for x in rows])
        util = np.array([din4150_3.assess(x.ppv_mm_s, x.dominant_frequency_hz if math.isfinite(x.dominant_frequency_hz)
                                          else 1.0, line, location).utilisation for x in rows])
        samples[r] = {"ppv_mm_s": ppv, "kb_fmax": np.array([x.kb_fmax for x in rows]),
                      "vdb_max": np.array([x.vdb_max for x in rows]), "din4150_3_utilisation": util,
                      "dominant_frequency_hz": np.array([x.dominant_frequency_hz for x in rows])}
        s = {}
        draws = [(inp.label, ens.u[:, k]) for k, inp in enumerate(ens.inputs)]
        if mobility_uncertain:
            draws.append(("mobility (measurement)", mob_draw[:, j]))
        for label, x in draws:
            if np.ptp(x) > 0 and np.ptp(ppv) > 0:
                rho = stats.spearmanr(x, ppv).statistic
                s[label] = max(s.get(label, 0.0), float(rho) ** 2 if np.isfinite(rho) else 0.0)
        sens[r] = s
    return Interval(confidence, samples, sens, list(ens.inputs))


def format_interval(value: float, bounds, source: str, unit: str = "", digits: int = 3, confidence: float = 0.9) -> str:
    """'1.33 mm/s (90 %: 0.92–1.88, mostly unsprung mass)'; a central value outside its interval says so."""
    lo, hi = bounds
    u = f" {unit}" if unit else ""
    if lo is None:
        return f"{value:.{digits}g}{u}"
    where = "" if source in ("", None) else (f", mostly {source}" if source not in ("none", "no single input")
                                             else f", {source} dominant" if source == "no single input" else "")
    outside = "" if lo <= value <= hi else ", the central value outside it"
    return f"{value:.{digits}g}{u} ({confidence * 100:.0f} %: {lo:.{digits}g}–{hi:.{digits}g}{where}{outside})"


def fixed_force_ensemble(rec: ForceRecord, samples: int = DEFAULT_SAMPLES) -> ForceEnsemble:
    """An ensemble of ``samples`` copies of known forces (a forces CSV whose vehicle, track and
    defect are not known): its interval holds the mobility's random error only."""
    if samples < 10:
        raise ValueError(f"an interval needs at least 10 samples, got {samples}")
    tile = lambda x: np.broadcast_to(x, (samples, x.size))  # noqa: E731
    return ForceEnsemble([], np.zeros((samples, 0)), tile(rec.total_dynamic_force_n()),
                         tile(rec.rail_dynamic_force_n("left")), tile(rec.rail_dynamic_force_n("right")),
                         float(rec.time_s[0]), rec.fs_hz, rec)


@dataclasses.dataclass(frozen=True)
class ReceiverInterval:
    """One receiver's interval of a passage: bounds of PPV [m/s], KB_Fmax [-], VdB [dB]; the input
    that moves the PPV most; the confidence; whether the measured PPV lies inside (None: not measured)."""
    ppv_m_s: tuple
    kb_fmax: tuple
    vdb: tuple
    largest_source: str
    confidence: float
    inside: bool | None = None


def passage_intervals(vehicle: str, track: str, defect: Defect, speed_m_s: float, speed_sd_m_s: float, mob,
                      receivers, samples: int = DEFAULT_SAMPLES, confidence: float = DEFAULT_CONFIDENCE,
                      fs_hz: float = 2048.0, executor=None, measured_ppv_m_s: dict | None = None,
                      seed_text: str = "") -> dict:
    """{receiver: ReceiverInterval} of one passage (the comparator's: at its estimated speed with its
    uncertainty); ``measured_ppv_m_s`` {receiver: PPV [m/s]} says inside or not."""
    sd = speed_sd_m_s if math.isfinite(speed_sd_m_s) and speed_sd_m_s > 0 else 0.0
    pi = PassageInputs(vehicle, track or "ballasted", defect, speed_m_s, sd)
    ens = force_ensemble(pi, samples, seed=zlib.crc32(seed_text.encode()), fs_hz=fs_hz, executor=executor)
    iv = propagate(ens, mob, confidence)
    out = {}
    for r in receivers:
        lo, hi = (x * 1e-3 if x is not None else math.nan for x in iv.bounds(r, "ppv_mm_s"))
        ppv = (measured_ppv_m_s or {}).get(r, math.nan)
        out[r] = ReceiverInterval((lo, hi), tuple(iv.bounds(r, "kb_fmax")), tuple(iv.bounds(r, "vdb_max")),
                                  iv.largest_source(r), confidence, bool(lo <= ppv <= hi) if math.isfinite(ppv) else None)
    return out


class IntervalCoverage:
    """Per receiver, the passages predicted with an interval whose PPV was measured, and how many of
    them lay inside it: coverage(receiver) → (n, share inside [-], NaN when n = 0)."""

    def __init__(self):
        self.n: dict = {}
        self.inside: dict = {}

    def add(self, intervals: dict) -> None:
        for r, iv in intervals.items():
            if iv.inside is None:
                continue
            self.n[r] = self.n.get(r, 0) + 1
            self.inside[r] = self.inside.get(r, 0) + int(iv.inside)

    def coverage(self, receiver: str) -> tuple[int, float]:
        n = self.n.get(receiver, 0)
        return n, (self.inside[receiver] / n if n else math.nan)
