"""The defect from the passages: the height (and type) that explains the measured PPVs.

The forward model is the hybrid prediction itself: for a passage of vehicle ``vehicle`` at the
speed estimated from its axle impacts, PPV_r(h) at every receiver r of the site's mobility, for a
defect of type ``defect_type`` and height h. PPV_r(h) is computed on a grid of heights per
(vehicle, speed) and interpolated in log–log (it is close to a power law in h: seed 001 fig. 8,
docs/validation.md). Each passage i gives its own estimate

    ĥ_i = argmin_h Σ_r (ln PPV_meas,r − ln PPV_r(h; V_i))²,

and the passages combine as the geometric mean ĥ = exp(mean ln ĥ_i), with a 95 % interval from
the scatter of ln ĥ_i (Student t, n − 1 degrees of freedom) widened by a stated systematic
uncertainty of the model (default 10 % in h: the one-point assumption and the mobility's error,
see ``MODEL_UNCERTAINTY``). The interval therefore shrinks with more passages down to that floor.
An estimate on the edge of the searched heights is reported as an open interval, never as a number.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from railvib.prediction.mobility import Mobility

#: relative systematic uncertainty of a height estimate (1 σ in ln h): the moving-load error of the
#: one-point prediction and the mobility's measurement error (assumed; docs/validation.md)
MODEL_UNCERTAINTY = 0.10
#: searched heights [m]: 0.1–8 mm
HEIGHT_GRID_M = tuple(float(x) for x in np.geomspace(1e-4, 8e-3, 9))
#: lengths of the defect types whose size is not inverted [m] (seed 001: 5 mm; the ramp 50 mm)
DEFAULT_LENGTH_M = {"ramp": 0.05, "pulse": 5e-3, "negative_pulse": 5e-3, "rectangular_joint": 6e-3}


@dataclasses.dataclass
class Observation:
    """One passage as measured: speed [m/s] (from the axle impacts), vehicle id, the measured PPV
    [m/s] per receiver name of the mobility, and its start time [s] (sample clock, for trends)."""
    speed_m_s: float
    vehicle: str
    ppv_m_s: dict
    start_s: float = 0.0


@dataclasses.dataclass
class HeightEstimate:
    """Height of a defect of ``defect_type`` [m] with its 95 % interval; ``open_low``/``open_high``
    when the best fit lies on the edge of the searched heights (the bound is then the edge)."""
    defect_type: str
    height_m: float
    low_m: float
    high_m: float
    passages: int
    per_passage_m: list
    rms_residual_db: float
    open_low: bool = False
    open_high: bool = False
    #: standard error of ln h from the passages' scatter alone [-] (inf for one passage): what a
    #: trend over days weighs by — the systematic model uncertainty is common to every estimate
    #: of one site and cancels in a change
    sigma_ln_stat: float = math.inf

    def as_dict(self) -> dict:
        def mm(x):
            return None if x is None or not math.isfinite(x) else round(x * 1e3, 4)
        return {"type": self.defect_type, "height_mm": mm(self.height_m),
                "height_mm_low": None if self.open_low else mm(self.low_m),
                "height_mm_high": None if self.open_high else mm(self.high_m),
                "open_low": self.open_low, "open_high": self.open_high,
                "rms_residual_db": round(self.rms_residual_db, 3)}


class ForwardModel:
    """PPV per receiver [m/s] of the hybrid prediction for (vehicle, speed, type, height), cached
    on a grid of heights per (vehicle, type, speed rounded to 0.1 km/h)."""

    def __init__(self, mob: Mobility, track: str = "ballasted", length_m: float | None = None,
                 heights_m=HEIGHT_GRID_M, rails: str = "both"):
        self.mob, self.track = mob, track
        self.length_m = None if length_m is None else float(length_m)
        self.heights = np.asarray(heights_m, dtype=float)
        self.rails = rails
        self._cache: dict = {}

    def _defect(self, kind, h):
        from railvib.physics import Defect
        length = self.length_m if self.length_m is not None else DEFAULT_LENGTH_M.get(kind, 5e-3)
        try:
            return Defect(kind, h, length, rails=self.rails)
        except TypeError:  # a physics build without one-rail defects
            if self.rails != "both":
                raise ValueError("this physics build models defects on both rails only") from None
            return Defect(kind, h, length)

    def curve(self, vehicle: str, defect_type: str, speed_m_s: float) -> np.ndarray:
        """PPV [m/s] on the height grid, shape (n_heights, n_receivers)."""
        key = (vehicle, defect_type, round(speed_m_s * 3.6, 1))
        if key not in self._cache:
            from railvib.physics import simulate_passage
            from railvib.prediction.study import receiver_metrics
            rows = []
            for h in self.heights:
                res = simulate_passage(vehicle, self.track, self._defect(defect_type, float(h)), key[2] / 3.6)
                m, _, _ = receiver_metrics(self.mob, res)
                rows.append([m[r]["ppv_mm_s"] * 1e-3 for r in self.mob.receivers])
            self._cache[key] = np.array(rows)
        return self._cache[key]

    def ppv(self, vehicle, defect_type, speed_m_s, height_m) -> np.ndarray:
        """Interpolated PPV [m/s] per receiver at ``height_m`` (log–log)."""
        c = self.curve(vehicle, defect_type, speed_m_s)
        lh = np.log(self.heights)
        return np.exp([np.interp(math.log(height_m), lh, np.log(c[:, r])) for r in range(c.shape[1])])


def _fit_one(model: ForwardModel, obs: Observation, defect_type: str):
    """(ĥ [m], residual [ln units] per receiver at ĥ, on_edge: -1/0/+1) of one passage."""
    names = [r for r in model.mob.receivers if r in obs.ppv_m_s and obs.ppv_m_s[r] > 0]
    if not names:
        raise ValueError("the passage has no measured PPV at any receiver of the mobility "
                         f"({', '.join(model.mob.receivers)})")
    idx = [model.mob.receivers.index(r) for r in names]
    meas = np.log([obs.ppv_m_s[r] for r in names])
    c = np.log(model.curve(obs.vehicle, defect_type, obs.speed_m_s)[:, idx])
    lh = np.log(model.heights)
    fine = np.linspace(lh[0], lh[-1], 801)
    pred = np.array([np.interp(fine, lh, c[:, k]) for k in range(len(idx))])  # (n_r, n_fine)
    cost = ((pred - meas[:, None]) ** 2).sum(axis=0)
    best = int(np.argmin(cost))
    edge = -1 if best == 0 else (1 if best == fine.size - 1 else 0)
    return math.exp(fine[best]), pred[:, best] - meas, edge


def invert_height(observations: list, mob: Mobility, defect_type: str, model: ForwardModel | None = None,
                  confidence: float = 0.95, model_uncertainty: float = MODEL_UNCERTAINTY) -> HeightEstimate:
    """The defect height that explains the measured PPVs of ``observations`` (see module doc)."""
    from scipy import stats
    if not observations:
        raise ValueError("no passages to invert")
    model = model or ForwardModel(mob)
    fits = [_fit_one(model, o, defect_type) for o in observations]
    lnh = np.log([f[0] for f in fits])
    resid = np.concatenate([f[1] for f in fits])
    n = lnh.size
    mean = float(lnh.mean())
    if n >= 2:
        se = float(lnh.std(ddof=1)) / math.sqrt(n)
        half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * se
    else:
        se = half = float("inf")  # one passage: no scatter to judge by
    sys_half = float(stats.norm.ppf(0.5 + confidence / 2)) * model_uncertainty
    half = math.hypot(half, sys_half) if math.isfinite(half) else half
    edges = [f[2] for f in fits]
    lo_edge, hi_edge = model.heights[0], model.heights[-1]
    est = HeightEstimate(defect_type, math.exp(mean), math.exp(mean - half) if math.isfinite(half) else 0.0,
                         math.exp(mean + half) if math.isfinite(half) else float("inf"), n,
                         [math.exp(x) for x in lnh], float(20 / math.log(10) * math.sqrt(np.mean(resid ** 2))),
                         sigma_ln_stat=se)
    est.open_low = bool(-1 in edges or est.low_m <= lo_edge)
    est.open_high = bool(1 in edges or est.high_m >= hi_edge or not math.isfinite(half))
    if est.open_low:
        est.low_m = lo_edge
    if est.open_high:
        est.high_m = hi_edge
    return est


def invert_type(observations: list, mob: Mobility, types=("step_up", "step_down", "pulse", "ramp"),
                model: ForwardModel | None = None, margin_db: float = 0.5) -> tuple[HeightEstimate, dict, list]:
    """The type (and its height) with the smallest rms residual of ln PPV over passages and
    receivers; returns (best, {type: estimate}, ambiguous), ``ambiguous`` listing the other types
    whose residual is within ``margin_db`` [dB] of the best — PPVs alone then do not tell them
    apart (seed 001 fig. 6: the types differ by a few dB at one speed; passages at different
    speeds separate them, as the step-up rises with speed and the pulse does not)."""
    model = model or ForwardModel(mob)
    out = {t: invert_height(observations, mob, t, model) for t in types}
    best = min(out.values(), key=lambda e: e.rms_residual_db)
    ambiguous = [t for t, e in out.items() if t != best.defect_type and e.rms_residual_db - best.rms_residual_db < margin_db]
    return best, out, ambiguous


@dataclasses.dataclass
class Trend:
    """Growth of a defect over time from dated height estimates: ``rate_per_day`` is d(ln h)/dt
    [1/day] (0.01 ≈ +1 %/day) with its 95 % interval; ``warning`` is set when the growth is
    significant (the interval's lower bound above ``min_rate_per_day``) or the latest estimate
    exceeds ``action_height_m``."""
    rate_per_day: float
    rate_low: float
    rate_high: float
    days: float
    estimates: int
    latest_height_m: float
    warning: str = ""


def defect_trend(dated: list, min_rate_per_day: float = math.log(1.1) / 30, action_height_m: float | None = None,
                 confidence: float = 0.95) -> Trend:
    """Weighted least squares of ln h against time over ``dated`` = [(time_s, HeightEstimate)];
    each estimate weighted by its statistical standard error (HeightEstimate.sigma_ln_stat; the
    systematic model uncertainty, common to all, does not blur a change), or by its interval
    (σ = ln(high/low) / (2 z)) where that is unknown. Needs ≥ 2 estimates with closed intervals on
    ≥ 2 distinct days; a growth of 10 % per 30 days is the default warning rate."""
    from scipy import stats
    pts = [(t, e) for t, e in dated if not (e.open_low or e.open_high) and e.height_m > 0]
    if len(pts) < 2:
        raise ValueError(f"a trend needs at least 2 estimates with closed intervals, got {len(pts)}")
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    t = np.array([p[0] for p in pts]) / 86400.0
    if np.ptp(t) < 1.0:
        raise ValueError(f"the estimates span {np.ptp(t):.2f} days; a trend needs at least one day")
    y = np.log([p[1].height_m for p in pts])
    sig = np.array([p[1].sigma_ln_stat if math.isfinite(p[1].sigma_ln_stat) and p[1].sigma_ln_stat > 0
                    else math.log(p[1].high_m / p[1].low_m) / (2 * z) for p in pts])
    w = 1.0 / sig ** 2
    tm = (w * t).sum() / w.sum()
    slope = float((w * (t - tm) * (y - (w * y).sum() / w.sum())).sum() / (w * (t - tm) ** 2).sum())
    se = math.sqrt(1.0 / (w * (t - tm) ** 2).sum())
    latest = pts[int(np.argmax(t))][1]
    tr = Trend(slope, slope - z * se, slope + z * se, float(np.ptp(t)), len(pts), latest.height_m)
    reasons = []
    if tr.rate_low > min_rate_per_day:
        reasons.append(f"growing {100 * (math.exp(30 * slope) - 1):.0f} % per 30 days "
                       f"(95 % interval {100 * (math.exp(30 * tr.rate_low) - 1):.0f}–"
                       f"{100 * (math.exp(30 * tr.rate_high) - 1):.0f} %)")
    if action_height_m is not None and latest.low_m > action_height_m:
        reasons.append(f"height {latest.height_m * 1e3:.2f} mm above the action height {action_height_m * 1e3:.2f} mm")
    tr.warning = "; ".join(reasons)
    return tr
