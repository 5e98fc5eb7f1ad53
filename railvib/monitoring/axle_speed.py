"""Speed and vehicle of a passage from its axle-impact train (pure Python, no rclpy).

Every axle that crosses a local defect hits it once; at a receiver beside the track each hit is
a burst filtered by the ground. The bursts of a passage come at t0 + x_j / V, x_j the axle
positions of the vehicle (config/vehicles/*.yaml, wheelsets' ``x_m``) and V its speed, and every
sensor sees the same train up to its own delay. :func:`estimate_speed`:

1. **Envelopes.** Per sensor and sub-band (10–22, 22–45, 45–90 Hz) the squared Hilbert magnitude
   of the band-passed velocity, summed over axes, low-passed at 25 Hz and sampled at 100 Hz; their
   sum (so that overlapping bursts do not cancel) square-rooted is the sensor's envelope.
2. **Search.** Per vehicle and speed on a logarithmic grid (1 %, 10–160 km/h) the template
   Σ_j g(t − x_j / V) for a decaying burst g (three decay times) and its normalised (Pearson)
   correlation with the envelope at every t0 (FFT), each sensor its own t0; the sensors' scores
   combined with weights r²/(1 − r²) of their best fit. The best coarse peaks are refined on a
   0.2 % grid; the sensor of the highest weight places its template freely, the others within
   ± ``max_delay_s`` of it.
3. **Vehicle.** At each vehicle's best (V, t0) an adaptive fit: one burst envelope g ≥ 0 learned
   from the data (non-negative sums of unimodal bumps, which cannot take in a neighbouring
   axle), then one amplitude per axle. The vehicle score is the correlation of that fit [-].
   A vehicle matches if its score ≥ ``min_score``, at most ``max_missing`` of its axles lack a
   burst, and no burst its layout does not explain stands above ``max_unexplained`` of a typical
   axle (and 5 σ of the noise) — in the cleanest of the strong sensors: a missing axle or an extra
   impact shows in every sensor. That rejects a layout that explains only part of the train (an
   AM96 against a library of the T2006: the T2006's three bogies fit every other AM96 bogie).
4. **Speed.** Matched filtering again, each sensor with its own learned g, around the best speed,
   and per sensor × sub-band channel its own speed with a profile-likelihood interval: the fit
   a·template + b has RSS = N var(e)(1 − r²), so the k σ interval is where
   r² ≥ r_max² − k²(1 − r_max²)/N_eff (N_eff independent residual samples); σ = the 2 σ half-width
   / 2, or the curvature's σ if wider. The speed is the channels' inverse-variance mean, its
   standard uncertainty inflated by their scatter (Birge ratio): overlapping bursts interfere
   differently in each band, so the scatter shows what the model misses.

It says so instead of returning a confident wrong number (method ``nominal``: the configured
nominal speed, NaN if none; the ``note`` says why): no usable signal; too few impacts; no vehicle
matched ("no vehicle matched (...)"); the best speed on the edge of the search range; no channel
with a closed interval; an uncertainty above ``max_relative_uncertainty``.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from railvib.config import ConfigError, Fields, available, config_path, load_yaml
from railvib.signal.designed import designed_once

AXLE_SPACING = "axle_spacing"
ANNOUNCED = "announced"
NOMINAL = "nominal"
UNKNOWN = "unknown"
NO_VEHICLE = "no vehicle matched"


@dataclass(frozen=True)
class AxleLayout:
    """A vehicle's axle positions: ``x_m`` [m] behind the leading axle, front first."""
    vehicle_id: str
    name: str
    x_m: tuple

    @property
    def length_m(self) -> float:
        """Leading to trailing axle [m]."""
        return float(self.x_m[-1])


def load_layout(vehicle_id) -> AxleLayout:
    """The axle layout of ``config/vehicles/<vehicle_id>.yaml`` (or a YAML path); ConfigError
    naming file and field if it has fewer than two wheelsets or they are not front to rear."""
    path = config_path("vehicles", vehicle_id)
    if not path.is_file() and path.parent.resolve() == config_path("vehicles", "x").parent.resolve():
        raise ConfigError(path, None, f"a vehicle of config/vehicles ({', '.join(available('vehicles'))}); "
                                      f"no vehicle {str(vehicle_id)!r}")
    f = Fields(load_yaml(path), path)
    xs = [w.number("x_m") for w in f.items("wheelsets")]
    if len(xs) < 2:
        raise ConfigError(path, "wheelsets", "at least two wheelsets to estimate a speed from their spacing",
                          len(xs), has_got=True)
    if any(b <= a for a, b in zip(xs, xs[1:])):
        raise ConfigError(path, "wheelsets", "x_m strictly increasing rearwards", xs, has_got=True)
    vid = str(vehicle_id) if not str(vehicle_id).endswith((".yaml", ".yml")) else path.stem
    return AxleLayout(vid, str(f.data.get("name", vid)), tuple(x - xs[0] for x in xs))


def load_layouts(vehicle_ids=None) -> list[AxleLayout]:
    """Layouts of the given vehicle ids (default: every file in config/vehicles)."""
    ids = list(vehicle_ids) if vehicle_ids else available("vehicles")
    return [load_layout(v) for v in ids]


@dataclass
class SensorSegment:
    """The buffered samples of one sensor around a passage: t0_s [s] of the first sample,
    fs_hz [Hz], samples [n_axes, n] m/s (gaps filled with 0)."""
    sensor_id: str
    t0_s: float
    fs_hz: float
    samples: np.ndarray
    gap_samples: int = 0          # samples missing inside (lost chunks, invalid data, device gaps)
    truncated: bool = False       # the passage outlasted the buffer: the segment misses its end
    start_missed: bool = False    # the stream began (or had a gap) just before: the head may be missing


@dataclass
class SpeedSettings:
    """Settings of the estimator (SI units)."""
    v_min_m_s: float = 10.0 / 3.6          # search range of the speed [m/s]
    v_max_m_s: float = 160.0 / 3.6
    coarse_step: float = 0.01              # relative step of the coarse speed grid [-]
    fine_step: float = 0.002               # ... of the fine grid around each candidate [-]
    fine_span: float = 0.02                # ± relative span of the fine grid [-]
    candidates: int = 3                    # coarse peaks refined per vehicle
    sigma_span: float = 0.06               # ± relative span where each channel's own peak is sought [-]
    max_relative_uncertainty: float = 0.05 # above: the speed is not reported as measured [-]
    max_delay_s: float = 0.3               # largest delay of a sensor's impacts behind the best sensor's [s]
    bands_hz: tuple = ((10.0, 22.0), (22.0, 45.0), (45.0, 90.0))  # sub-bands of the envelope [Hz]
    env_rate_hz: float = 100.0             # envelope sample rate [Hz]
    env_smooth_hz: float = 25.0            # envelope low-pass [Hz]
    decay_s: tuple = (0.03, 0.07, 0.15)    # decay times of the burst envelope tried [s]
    rise_s: float = 0.01                   # its rise time [s]
    min_score: float = 0.7                 # adaptive-fit correlation below which no vehicle matched [-]
    seen_fraction: float = 0.3             # an axle's burst counts if above this share of the typical one [-]
    max_missing: float = 0.1               # share of the layout's axles allowed without a burst [-]
    lead_s: float = 0.3                    # the first impact at least this long after the segment's start [s]
    max_unexplained: float = 0.6           # largest burst outside the layout, share of the typical one [-]
    unexplained_sigmas: float = 5.0        # ... counted only above this many σ of the noise [-]
    strong_fraction: float = 0.5           # sensors of at least this share of the top weight decide the checks [-]
    min_snr: float = 3.0                   # envelope peak over its noise floor for a sensor to count [-]
    nominal_speed_m_s: float = math.nan    # fallback speed [m/s] (NaN: none; the consumer uses its own)


@dataclass
class SpeedEstimate:
    """What the axle-impact train says: speed [m/s] and its standard uncertainty [m/s], the method
    (axle_spacing | nominal), the vehicle id ("" if none matched) and its score [-] (correlation of
    the impact envelope with the vehicle's impact train, NaN if not evaluated), a note saying why
    when there is no estimate, the first impact [s] (sample clock), and per vehicle its best
    {"score", "speed_m_s", "template_score", "missing", "unexplained"}."""
    speed_m_s: float = math.nan
    speed_uncertainty_m_s: float = math.nan
    speed_method: str = NOMINAL
    vehicle: str = ""
    vehicle_score: float = math.nan
    note: str = ""
    first_impact_s: float = math.nan
    sensors_used: list = field(default_factory=list)
    candidates: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-friendly (NaN → None), speeds also in km/h."""
        def num(x, k=1.0):
            return None if x is None or not math.isfinite(x) else float(x) * k
        return {"vehicle": self.vehicle, "vehicle_score": num(self.vehicle_score),
                "speed_kmh": num(self.speed_m_s, 3.6), "speed_uncertainty_kmh": num(self.speed_uncertainty_m_s, 3.6),
                "speed_method": self.speed_method, "speed_note": self.note,
                "first_impact_s": num(self.first_impact_s), "sensors_used": list(self.sensors_used),
                "candidates": {k: {"score": num(v["score"]), "speed_kmh": num(v["speed_m_s"], 3.6)}
                               for k, v in self.candidates.items()}}


def _fallback(s: SpeedSettings, note: str, **kw) -> SpeedEstimate:
    return SpeedEstimate(speed_m_s=s.nominal_speed_m_s, speed_method=NOMINAL, note=note, **kw)


# ---------------------------------------------------------------------------------------------
@designed_once
def _butter_sos(order: int, wn, btype: str, fs: float) -> np.ndarray:
    """signal.butter(order, wn, btype, fs=fs, output="sos"), designed once per process; ``wn`` a
    cut-off [Hz] or a (low, high) tuple [Hz]."""
    from scipy import signal
    return signal.butter(order, list(wn) if isinstance(wn, tuple) else wn, btype=btype, fs=fs, output="sos")


def envelope(seg: SensorSegment, s: SpeedSettings) -> tuple[np.ndarray, list, float]:
    """Amplitude envelopes of the segment at exactly ``env_rate_hz`` [Hz]: of all sub-bands together
    and of each sub-band [m/s] (√ of the squared Hilbert magnitude summed over axes, low-passed at
    ``env_smooth_hz``), and that rate. Sub-bands above 0.45 fs are left out."""
    from railvib.signal.envelope import analytic_power, sosfiltfilt
    x = np.atleast_2d(np.asarray(seg.samples, dtype=float))
    fs = seg.fs_hz
    n = x.shape[1]
    t_out = np.arange(int(math.floor((n - 1) / fs * s.env_rate_hz)) + 1) / s.env_rate_hz
    smooth = _butter_sos(2, min(s.env_smooth_hz, 0.4 * s.env_rate_hz), "lowpass", fs)
    bands = []
    for lo, hi in s.bands_hz:
        hi = min(hi, 0.45 * fs)
        if hi <= lo * 1.2:
            continue
        sos = _butter_sos(4, (lo, hi), "bandpass", fs)
        y = sosfiltfilt(sos, x, axis=1)
        energy = sosfiltfilt(smooth, analytic_power(y, axis=1).sum(axis=0))
        bands.append(np.maximum(np.interp(t_out, np.arange(n) / fs, energy), 0.0))
    if not bands:
        return np.zeros(t_out.size), [], s.env_rate_hz
    return np.sqrt(sum(bands)), [np.sqrt(b) for b in bands], s.env_rate_hz


def _kernel(decay_s: float, rise_s: float, rate: float) -> np.ndarray:
    """Envelope of one impact burst: (1 − e^(−t/rise)) e^(−t/decay), t ≥ 0, at ``rate`` [Hz]."""
    n = int(math.ceil(5 * decay_s * rate)) + 1
    t = np.arange(n) / rate
    return (1.0 - np.exp(-t / rise_s)) * np.exp(-t / decay_s)


class _Templates:
    """Templates Σ_j g(t − x_j / V) for every speed of a grid [n_speeds, L] (the first impact at
    sample 0), their lengths [samples], sums, and their spectra per FFT size (computed once)."""

    def __init__(self, x_m, speeds, g, rate):
        x = np.asarray(x_m, dtype=float)
        g = np.asarray(g, dtype=float)
        idx = x[None, :] / np.asarray(speeds, dtype=float)[:, None] * rate
        i0 = np.floor(idx).astype(int)
        w = idx - i0
        self.lengths = i0[:, -1] + 2 + g.size
        L = int(self.lengths.max())
        nv, gs = idx.shape[0], g.size
        # each impact split between its two neighbouring samples, convolved with g: (1 − w) g from
        # the first on plus w g from the second, summed into the rows
        h = (1.0 - w)[:, :, None] * np.append(g, 0.0) + w[:, :, None] * np.insert(g, 0, 0.0)
        cols = (np.arange(nv) * L)[:, None, None] + i0[:, :, None] + np.arange(gs + 1)
        m = np.bincount(cols.ravel(), h.ravel(), minlength=nv * L).reshape(nv, L)
        self.m = m
        self.sum = m.sum(axis=1)
        self.sum2 = (m ** 2).sum(axis=1)
        self._spec = {}

    def spectrum(self, nfft: int, first_row: int = 0) -> np.ndarray:
        """conj(DFT) at size nfft of the templates from row ``first_row`` on (for the
        cross-correlation); only rows no longer than nfft are exact."""
        from scipy import fft
        got = self._spec.get(nfft)
        if got is None or got[0] > first_row:
            got = self._spec[nfft] = (first_row, np.conj(fft.rfft(self.m[first_row:], nfft, axis=1)))
        return got[1][first_row - got[0]:]


#: coarse-grid templates, the same for every passage: (layout, grid, burst, rate) → _Templates
#: (the default settings and the T2006 and AM96: 6 entries, 22 MB)
_COARSE_TEMPLATES: dict = {}
_COARSE_TEMPLATES_MAX = 12


def _coarse_templates(x_m, speeds, g, rate) -> _Templates:
    """_Templates(x_m, speeds, g, rate) made once per process (a few MB each; the spectra, which
    depend on the record's length, stay with each caller's copy)."""
    key = (tuple(x_m), speeds.tobytes(), g.tobytes(), float(rate))
    T = _COARSE_TEMPLATES.get(key)
    if T is None:
        if len(_COARSE_TEMPLATES) >= _COARSE_TEMPLATES_MAX:
            _COARSE_TEMPLATES.clear()
        T = _COARSE_TEMPLATES[key] = _Templates(x_m, speeds, g, rate)
    out = copy.copy(T)           # the templates shared, the spectra the caller's own
    out._spec = {}
    return out


def _correlate(e: np.ndarray, T: _Templates, lo=None, hi=None, first: int = 0, nfft: int | None = None):
    """Best Pearson correlation over the placement t0 of each template inside the envelope e, with
    t0 interpolated [samples]; −inf / NaN where a template does not fit in e. ``lo``, ``hi`` (per
    template, samples): t0 only within [lo, hi]; never before ``first`` (a quiet lead).

    The cross-correlation by FFT at size ``nfft`` ≥ len(e) (default: the first fast size; several
    envelopes against the same templates share one, and the templates' spectra with it): a
    template that fits in e never wraps around at the placements allowed; templates that do not
    fit are not transformed."""
    from scipy import fft
    n = e.size
    nv = T.m.shape[0]
    r_best = np.full(nv, -np.inf)
    t_best = np.full(nv, np.nan)
    lengths = T.lengths
    ok = lengths <= n
    se = e.std()
    if not ok.any() or se <= 0:
        return r_best, t_best
    r0 = int(np.flatnonzero(ok)[0])                  # the speeds are ascending: the rest fit too
    nfft = _nfft([e]) if nfft is None else max(int(nfft), n)
    E = fft.rfft(e, nfft)
    M = T.spectrum(nfft, r0)
    mm = T.sum / n
    sm = np.sqrt(np.maximum(T.sum2 / n - mm ** 2, 1e-300))
    # t0 allowed in [k_lo, k_hi] per template (inside e, after the lead, within lo..hi)
    k_lo = np.full(nv, float(first))
    k_hi = (n - lengths).astype(float)
    if lo is not None:
        k_lo = np.maximum(k_lo, np.asarray(lo, dtype=float))
        k_hi = np.minimum(k_hi, np.asarray(hi, dtype=float))
    em = e.mean()
    for b in range(r0, nv, 64):
        sl = slice(b, min(b + 64, nv))
        lo_b, hi_b = k_lo[sl], k_hi[sl]
        live = (lo_b <= hi_b) & ok[sl]
        if not live.any():
            continue
        # only the columns some template may take (and one each side, for the refinement)
        c0 = max(int(math.ceil(lo_b[live].min())) - 1, 0)
        c1 = min(int(math.floor(hi_b[live].max())) + 2, n)
        if c1 <= c0:
            continue
        xc = fft.irfft(E[None, :] * M[b - r0:sl.stop - r0], nfft, axis=1)[:, c0:c1]
        r = (xc / n - em * mm[sl, None]) / (se * sm[sl, None])
        kk = np.arange(c0, c1)[None, :]
        r[(kk < lo_b[:, None]) | (kk > hi_b[:, None])] = -np.inf
        k = np.argmax(r, axis=1)
        rows = np.arange(r.shape[0])
        rk = r[rows, k]
        # parabolic refinement in t0 (the neighbours outside the band are outside the allowed range)
        kabs = k + c0
        km, kp = np.clip(k - 1, 0, c1 - c0 - 1), np.clip(k + 1, 0, c1 - c0 - 1)
        a, c = r[rows, km], r[rows, kp]
        fin = np.isfinite(a) & np.isfinite(c) & np.isfinite(rk) & (k > 0) & (k < c1 - c0 - 1)
        a, c, b_ = np.where(fin, a, 0.0), np.where(fin, c, 0.0), np.where(fin, rk, 0.0)
        den = a - 2 * b_ + c
        good = fin & (den < 0) & (kabs > 0) & (kabs < n - 1)
        d = np.where(good, 0.5 * (a - c) / np.where(good, den, -1.0), 0.0)
        r_best[sl] = np.where(np.isfinite(rk), rk - 0.25 * (a - c) * d, -np.inf)
        t_best[sl] = np.where(np.isfinite(rk), kabs + d, np.nan)
    r_best[~ok] = -np.inf
    t_best[~ok] = np.nan
    return r_best, t_best


def _nfft(envs) -> int:
    """The FFT size of cross-correlations with the envelopes ``envs``: the first fast size ≥ the longest."""
    from scipy import fft
    return fft.next_fast_len(max(e.size for e in envs), real=True)


def _lead(s: SpeedSettings, rate: float) -> int:
    """Samples of quiet lead before the first impact a template may be placed at (a train whose head
    is cut off must not fit)."""
    return int(round(s.lead_s * rate))


def _parabola(y, k):
    """Vertex offset [grid steps], value and second difference of the parabola through y[k−1..k+1]."""
    if k <= 0 or k >= y.size - 1 or not np.all(np.isfinite(y[k - 1:k + 2])):
        return 0.0, float(y[k]), math.nan
    a, b, c = y[k - 1], y[k], y[k + 1]
    den = a - 2 * b + c
    if den >= 0:
        return 0.0, float(b), math.nan
    d = 0.5 * (a - c) / den
    return float(d), float(b - 0.25 * (a - c) * d), float(den)


def _n_eff(resid: np.ndarray) -> float:
    """Independent samples in a residual: n / (1 + 2 Σ ρ_k), ρ summed up to its first zero."""
    r = resid - resid.mean()
    n = r.size
    if n < 4 or not np.any(r):
        return float(n)
    f = np.fft.rfft(r, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / ac[0]
    neg = np.flatnonzero(ac <= 0)
    kmax = int(neg[0]) if neg.size else n
    return n / max(1.0 + 2.0 * ac[1:kmax].sum(), 1.0)


def _model(n, rate, x_m, v, g, t0):
    """The template placed at t0 [samples] in a record of n samples."""
    m = np.zeros(n + g.size + 2)
    idx = t0 + np.asarray(x_m) / v * rate
    i0 = np.floor(idx).astype(int)
    w = idx - i0
    keep = (i0 >= 0) & (i0 + 1 < m.size)
    np.add.at(m, i0[keep], 1.0 - w[keep])
    np.add.at(m, i0[keep] + 1, w[keep])
    return np.convolve(m, g)[:n]


#: the burst-envelope family of the adaptive fit: onsets [s] around the impact (the zero-phase
#: smoothing spreads a burst both ways), rise times [s], decay times [s], and where it ends [s]
_ONSETS_S = (-0.03, -0.015, 0.0, 0.015, 0.03)
_RISES_S, _DECAYS_S, _G_END_S = (0.004, 0.015), (0.02, 0.04, 0.08, 0.16, 0.32), 0.8


def _basis(t_s: np.ndarray) -> np.ndarray:
    """Unimodal bumps (1 − e^(−u/rise)) e^(−u/decay), u = t − onset ≥ 0, onsets within ± 30 ms of
    the impact, [n_basis, len(t)]: their non-negative combinations are burst envelopes that rise
    and decay once (they cannot take in a neighbouring axle's burst). ``t_s`` may have leading
    dimensions: then [..., n_basis, t]."""
    t = np.asarray(t_s, dtype=float)
    u = t[None] - np.asarray(_ONSETS_S).reshape((-1,) + (1,) * t.ndim)        # [onset, ..., t]
    pos = (u >= 0) & (t[None] <= _G_END_S)
    uu = np.where(pos, u, 0.0)
    rise = 1.0 - np.exp(-uu[:, None] / np.asarray(_RISES_S).reshape((1, -1) + (1,) * t.ndim))
    decay = np.exp(-uu[:, None] / np.asarray(_DECAYS_S).reshape((1, -1) + (1,) * t.ndim))
    out = np.where(pos[:, None, None], rise[:, :, None] * decay[:, None, :], 0.0)  # [onset, rise, decay, ..., t]
    out = out.reshape((-1,) + t.shape)                                          # [basis, ..., t]
    return np.moveaxis(out, 0, -2) if t.ndim > 1 else out


def _axle_bases(n: int, tau: np.ndarray, rate: float) -> np.ndarray:
    """_basis(t − τ_j) on t = k / rate, k = 0..n−1, for every impact time τ_j [s],
    [n_axles, n_basis, n]: each evaluated only where it can be non-zero (t − τ_j from the earliest
    onset to the burst's end, one sample of margin each side), zero elsewhere."""
    nb = len(_ONSETS_S) * len(_RISES_S) * len(_DECAYS_S)
    width = int(math.ceil((_G_END_S - min(_ONSETS_S)) * rate)) + 4
    B = np.zeros((tau.size, nb, n + width))
    if not tau.size or n <= 0:
        return B[:, :, :n]
    i0 = np.clip(np.floor((tau + min(_ONSETS_S)) * rate) - 1, 0, n).astype(int)
    cols = i0[:, None] + np.arange(width)[None, :]                          # [axle, width], distinct per axle
    B[np.arange(tau.size)[:, None, None], np.arange(nb)[None, :, None], cols[:, None, :]] = \
        _basis(cols / rate - tau[:, None])
    return B[:, :, :n]


def _adaptive_fit(e, rate, x_m, v, t0, s: SpeedSettings):
    """The burst envelope g fitted to the envelope e for impacts at t0 + x_j/v [samples]: one
    shared g ≥ 0 from the unimodal family (non-negative least squares), then one non-negative
    amplitude per axle. Returns a dict: r (correlation of the shared-g fit), amp (per axle, in
    units of g), resid (of the per-axle fit), g (sampled from ``g_t0`` samples on)."""
    from scipy.optimize import nnls
    n = e.size
    tau = (t0 + np.asarray(x_m) / v * rate) / rate                   # impact times [s]
    B = _axle_bases(n, tau, rate)                                   # [axle, basis, n]
    X = np.column_stack([B.sum(axis=0).T, np.ones(n)])
    c, _ = nnls(X, e)
    fit = X @ c
    r = float(np.corrcoef(fit, e)[0, 1]) if fit.std() > 0 else 0.0
    G = np.einsum("abn,b->an", B, c[:-1])                           # g(t − τ_j) per axle
    A = np.column_stack([G.T, np.ones(n)])
    a, _ = nnls(A, e)
    resid = e - A @ a
    g_t0 = int(math.floor(min(_ONSETS_S) * rate))
    tg = np.arange(g_t0, int(math.ceil(_G_END_S * rate)) + 1) / rate
    g = c[:-1] @ _basis(tg)
    return {"r": r, "amp": a[:-1], "resid": resid, "g": g, "g_t0": g_t0}


def _impact_check(e, rate, x_m, v, t0, s: SpeedSettings) -> dict:
    """Whether every axle of the layout placed at (v, t0 [samples]) has its burst in the envelope e,
    and whether bursts are left where the layout has none, from the adaptive fit: {"r": its
    correlation, "missing": the share of axles whose amplitude is below ``seen_fraction`` of the
    median axle, "unexplained": the largest matched-filter amplitude of the residual over the
    median axle (0 unless it stands ``unexplained_sigmas`` above the noise of the quiet parts),
    "g": the fitted burst envelope (peak 1; None if there is none)}."""
    f = _adaptive_fit(e, rate, x_m, v, t0, s)
    amp = f["amp"]
    ref = float(np.median(amp))
    g = f["g"]
    if ref <= 0 or g.max() <= 0:
        return {"r": f["r"], "missing": 1.0, "unexplained": 0.0, "g": None}
    ref *= float(g.max())                          # the median axle's envelope peak
    g = np.maximum(g, 0.0) / g.max()
    out = {"r": f["r"], "missing": float(np.mean(amp < s.seen_fraction * np.median(amp))), "unexplained": 0.0,
           "g": g}
    n = e.size
    nfft = 1 << int(math.ceil(math.log2(n + g.size)))
    mf = np.fft.irfft(np.fft.rfft(f["resid"], nfft) * np.conj(np.fft.rfft(g, nfft)), nfft)[:n] / float(g @ g)
    mf = np.roll(mf, -f["g_t0"])[: n - g.size] if n > g.size else mf[:0]   # amplitude of an extra impact at t
    if not mf.size:
        return out
    full = np.fft.irfft(np.fft.rfft(e - e.mean(), nfft) * np.conj(np.fft.rfft(g, nfft)), nfft)[:n] / float(g @ g)
    noise = _quiet_sigma(full[: n - g.size], rate)
    # a burst at an axle's own time is that axle's misfit, not an extra impact
    tau = t0 + np.asarray(x_m) / v * rate
    near = np.abs(np.arange(mf.size)[:, None] - tau[None, :]).min(axis=1) <= 0.05 * rate
    mf = np.where(near, -np.inf, mf)
    top = float(mf.max())
    out["unexplained"] = top / ref if top > s.unexplained_sigmas * noise else 0.0   # a burst, not noise
    return out


def _quiet_sigma(x: np.ndarray, rate: float, block_s: float = 0.5) -> float:
    """Standard deviation of x in its quiet parts: the median of the lowest fifth of the standard
    deviations of 0.5 s blocks (the noise, as the pre- and post-roll of a passage hold it)."""
    nb = max(int(block_s * rate), 4)
    k = x.size // nb
    if k < 1:
        return float(np.std(x))
    sd = np.sort(x[: k * nb].reshape(k, nb).std(axis=1))
    return float(np.median(sd[: max(k // 5, 1)]))


def _count_impacts(e, rate) -> int:
    """Distinct bursts in an envelope (peaks above 30 % of its range, ≥ 0.1 s apart)."""
    from scipy.signal import find_peaks
    floor = float(np.percentile(e, 10))
    top = float(e.max())
    if top <= floor:
        return 0
    pk, _ = find_peaks(e, height=floor + 0.3 * (top - floor), distance=max(int(0.1 * rate), 1),
                       prominence=0.15 * (top - floor))
    return int(pk.size)


def _speed_grid(lo: float, hi: float, step: float) -> np.ndarray:
    n = int(math.ceil(math.log(hi / lo) / math.log1p(step))) + 1
    return lo * np.exp(np.linspace(0.0, math.log(hi / lo), n))


def _envelopes(segments, s: SpeedSettings):
    """Envelopes of the usable segments (all on ``env_rate_hz``): (envelopes, per-band envelopes of
    each, sensor ids, start times [s], rate [Hz], why segments were left out). A segment that may
    miss impacts (a gap, a missed head or end, or loud from its first samples on) is left out: a
    train with a missing axle fits another speed."""
    envs, bands, used, starts, skipped = [], [], [], [], []
    for seg in segments:
        x = np.atleast_2d(np.asarray(seg.samples, dtype=float))
        if seg.gap_samples or seg.truncated or seg.start_missed:
            skipped.append(f"{seg.sensor_id}: " + ("samples missing" if seg.gap_samples else
                                                   "passage longer than the buffer" if seg.truncated else
                                                   "not seen from its start"))
            continue
        if x.size == 0 or x.ndim != 2 or not np.isfinite(x).all() or seg.fs_hz < 60.0 or x.shape[1] < seg.fs_hz:
            continue
        e, eb, _ = envelope(seg, s)
        floor = float(np.percentile(e, 10))
        snr = float(e.max() / floor) if floor > 0 else math.inf
        if not eb or not np.isfinite(e).all() or snr < s.min_snr:
            continue
        head = e[: max(int(0.25 * s.env_rate_hz), 1)]
        if head.mean() - floor > 0.25 * (e.max() - floor):
            skipped.append(f"{seg.sensor_id}: loud from its first samples (not seen from its start)")
            continue
        envs.append(e)
        bands.append(eb)
        used.append(seg.sensor_id)
        starts.append(seg.t0_s)
    return envs, bands, used, starts, s.env_rate_hz, skipped


def _combine(R: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted mean over sensors (rows) of the correlations; −inf where no sensor has one."""
    fin = np.isfinite(R)
    ww = w[:, None] * fin
    tot = ww.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(tot > 0, (np.where(fin, R, 0.0) * ww).sum(axis=0) / np.where(tot > 0, tot, 1.0), -np.inf)
    return out


def _coarse(lay: AxleLayout, envs, rate, s: SpeedSettings, kernels):
    """The coarse speed grid [m/s] and each sensor's best correlation over t0 and decay there."""
    coarse = _speed_grid(s.v_min_m_s, s.v_max_m_s, s.coarse_step)
    R = np.full((len(envs), coarse.size), -np.inf)
    for g in kernels:
        T = _coarse_templates(lay.x_m, coarse, g, rate)
        for j, e in enumerate(envs):
            R[j] = np.maximum(R[j], _correlate(e, T, first=_lead(s, rate), nfft=_nfft(envs))[0])
    return coarse, R


def _profiles(lay: AxleLayout, speeds, envs, w, starts, rate, s: SpeedSettings, kernels):
    """Each sensor's correlation and t0 [samples] at every speed [n_sensors, n_speeds], with the decay
    that fits it best, and those decay indices. The sensor of the highest weight places its
    template freely; the others within ± ``max_delay_s`` of it (they hear the same impacts,
    delayed by the propagation)."""
    ns = len(envs)
    ref = int(np.argmax(w))
    order = [ref] + [j for j in range(ns) if j != ref]
    R = np.full((ns, speeds.size), -np.inf)
    T0 = np.full((ns, speeds.size), np.nan)
    idx = np.zeros(ns, dtype=int)
    temp = {}
    for j in order:
        best = None
        for ik in range(len(kernels)):
            if ik not in temp:
                temp[ik] = _Templates(lay.x_m, speeds, kernels[ik], rate)
            if j == ref:
                r, t0 = _correlate(envs[j], temp[ik], first=_lead(s, rate), nfft=_nfft(envs))
            else:
                c = np.where(np.isfinite(T0[ref]), T0[ref] + (starts[ref] - starts[j]) * rate, -1e9)
                d = s.max_delay_s * rate
                r, t0 = _correlate(envs[j], temp[ik], c - d, np.where(np.isfinite(T0[ref]), c + d, -2e9),
                                   first=_lead(s, rate), nfft=_nfft(envs))
            if best is None or np.max(r) > np.max(best[0]):
                best = (r, t0, ik)
        R[j], T0[j], idx[j] = best
    return R, T0, idx


def _fit_vehicle(lay: AxleLayout, coarse, R, envs, w, starts, rate, s: SpeedSettings, kernels):
    """Best speed of one vehicle: the best peaks of the coarse score, each refined on a fine grid.
    Returns a dict (score, speed index, fine grid, per-sensor fine profiles and t0) or None if no
    template fits in the segments."""
    S = _combine(R, w)
    if not np.isfinite(S).any():
        return None
    pad = np.concatenate([[-np.inf], S, [-np.inf]])
    peaks = np.flatnonzero((pad[1:-1] >= pad[:-2]) & (pad[1:-1] >= pad[2:]) & np.isfinite(S))
    peaks = peaks[np.argsort(S[peaks])[::-1]][: s.candidates]
    best = None
    nf = int(round(s.fine_span / s.fine_step))
    for k in peaks:
        fine = coarse[k] * np.exp(np.arange(-nf, nf + 1) * math.log1p(s.fine_step))
        fine = fine[(fine >= s.v_min_m_s * (1 - 1e-9)) & (fine <= s.v_max_m_s * (1 + 1e-9))]
        r, t0, ik = _profiles(lay, fine, envs, w, starts, rate, s, kernels)
        Rf, t0f = r, t0
        Sf = _combine(Rf, w)
        if not np.isfinite(Sf).any():
            continue
        i = int(np.argmax(Sf))
        if best is None or Sf[i] > best["score"]:
            best = {"score": float(Sf[i]), "i": i, "speeds": fine, "S": Sf, "R": Rf,
                    "t0": t0f, "kernels": [kernels[q] for q in ik], "kernel_idx": ik}
    return best


def estimate_speed(segments, layouts, settings: SpeedSettings | None = None) -> SpeedEstimate:
    """Speed and vehicle of one passage from its sensors' segments (SensorSegment list) and the
    candidate vehicles' axle layouts (AxleLayout list). Never raises for bad data: the result's
    method is then ``nominal`` and its note says why."""
    s = settings or SpeedSettings()
    layouts = [lay for lay in layouts if len(lay.x_m) >= 2]
    if not layouts:
        return _fallback(s, "no vehicle layouts to match")
    envs, band_envs, used, starts, rate, skipped = _envelopes(segments, s)
    if not envs:
        why = "; ".join(skipped) if skipped else "noise only, too short, NaN or below 60 Hz"
        return _fallback(s, f"no sensor with a usable impact signal ({why})")
    n_imp = max(_count_impacts(e, rate) for e in envs)
    if n_imp < 2:
        return _fallback(s, f"too few impacts ({n_imp}) to estimate a speed", sensors_used=used)
    kernels = [_kernel(d, s.rise_s, rate) for d in s.decay_s]
    coarse = {lay.vehicle_id: _coarse(lay, envs, rate, s, kernels) for lay in layouts}
    # sensor weights: how much of its envelope an axle train explains at best, r² / (1 − r²)
    rbest = np.max([np.where(np.isfinite(R), R, -1.0).max(axis=1) for _, R in coarse.values()], axis=0)
    rb = np.clip(rbest, 0.0, 0.98)
    w = rb ** 2 / (1.0 - rb ** 2) + 1e-6
    fits, cands = {}, {}
    for lay in layouts:
        f = _fit_vehicle(lay, *coarse[lay.vehicle_id], envs, w, starts, rate, s, kernels)
        if f is None:
            cands[lay.vehicle_id] = {"score": math.nan, "speed_m_s": math.nan}
            continue
        v = float(f["speeds"][f["i"]])
        checks, wj = [], []
        f["g"] = [None] * len(envs)
        for j, e in enumerate(envs):
            if np.isfinite(f["t0"][j, f["i"]]):
                c = _impact_check(e, rate, lay.x_m, v, f["t0"][j, f["i"]], s)
                checks.append((c["r"], c["missing"], c["unexplained"]))
                f["g"][j] = c["g"]
                wj.append(w[j])
        ra, miss, unex = (np.array(c) for c in zip(*checks))
        wj = np.array(wj)
        strong = wj >= s.strong_fraction * wj.max()
        f["r_adapt"] = float(np.average(ra, weights=wj))
        # a missing axle or a burst no axle explains shows in every sensor that hears the impacts;
        # the cleanest of the strong sensors decides (rolling noise, building modes blur the others)
        f["missing"] = float(miss[strong].min())
        f["unexplained"] = float(unex[strong].min())
        fits[lay.vehicle_id] = (lay, f)
        cands[lay.vehicle_id] = {"score": f["r_adapt"], "speed_m_s": v, "template_score": f["score"],
                                 "missing": f["missing"], "unexplained": f["unexplained"]}
    common = dict(sensors_used=used, candidates=cands)
    if not fits:
        return _fallback(s, "passage too short for any vehicle's axle train in the speed range", **common)
    ok = {k: v for k, v in fits.items() if v[1]["r_adapt"] >= s.min_score and v[1]["missing"] <= s.max_missing
          and v[1]["unexplained"] <= s.max_unexplained}
    if not ok:
        vid, (lay, f) = max(fits.items(), key=lambda kv: kv[1][1]["r_adapt"])
        why = []
        if f["r_adapt"] < s.min_score:
            why.append(f"score {f['r_adapt']:.2f} < {s.min_score:.2f}")
        if f["missing"] > s.max_missing:
            why.append(f"{f['missing'] * 100:.0f} % of its axles without an impact")
        if f["unexplained"] > s.max_unexplained:
            why.append("impacts its layout does not explain")
        return _fallback(s, f"{NO_VEHICLE} (best {vid}: {', '.join(why)})", vehicle_score=f["r_adapt"], **common)
    vid, (lay, f) = max(ok.items(), key=lambda kv: kv[1][1]["r_adapt"])
    score = f["r_adapt"]
    speeds, i = f["speeds"], f["i"]
    t0s = f["t0"][:, i]
    if np.nanmin(t0s) < _lead(s, rate) + 0.05 * rate:
        return _fallback(s, f"{vid}: the train's first impact is at the start of the record (not seen from its "
                            f"start)", vehicle_score=score, **common)
    lnv = np.log(speeds)
    dln = math.log1p(s.fine_step)
    if speeds[i] <= s.v_min_m_s * (1 + s.coarse_step) or speeds[i] >= s.v_max_m_s / (1 + s.coarse_step):
        return _fallback(s, f"{NO_VEHICLE} (best {vid} at {speeds[i] * 3.6:.1f} km/h, on the edge of the search "
                            f"range {s.v_min_m_s * 3.6:.0f}-{s.v_max_m_s * 3.6:.0f} km/h)",
                         vehicle_score=score, **common)
    if i == 0 or i == speeds.size - 1:
        return _fallback(s, f"{vid}: no defined peak of the score", vehicle=vid, vehicle_score=score, **common)
    d, _, _ = _parabola(f["S"], i)
    v_common = math.exp(lnv[i] + d * dln)
    # the speed again with each sensor's own burst envelope (the adaptive fit's g): a matched filter
    gs = [g if g is not None else kernels[f["kernel_idx"][j]] for j, g in enumerate(f["g"])]
    v_common, ests, var = _final_speed(lay, envs, band_envs, w, starts, rate, v_common, f["t0"][:, i], gs, s)
    if not ests.size:
        return _fallback(s, f"{vid}: no sensor shows a defined speed peak", vehicle=vid,
                         vehicle_score=score, **common)
    # the speed: the channels' estimates by inverse variance; its uncertainty inflated by their
    # scatter (Birge ratio) — and never below the distance to the common peak of the sensors
    wt = 1.0 / var
    ln_hat = float((wt * ests).sum() / wt.sum())
    sig2 = 1.0 / wt.sum()
    if ests.size > 1:
        sig2 *= max(float((wt * (ests - ln_hat) ** 2).sum() / (ests.size - 1)), 1.0)
    sig2 = max(sig2, (ln_hat - math.log(v_common)) ** 2)
    v_hat = math.exp(ln_hat)
    sigma = v_hat * math.sqrt(sig2 + (0.25 * dln) ** 2)
    first = [starts[j] + f["t0"][j, i] / rate for j in range(len(envs)) if np.isfinite(f["t0"][j, i])]
    if sigma > s.max_relative_uncertainty * v_hat:
        return _fallback(s, f"{vid}: speed too uncertain ({v_hat * 3.6:.1f} ± {sigma * 3.6:.1f} km/h)", vehicle=vid,
                         vehicle_score=score, first_impact_s=min(first), **common)
    return SpeedEstimate(speed_m_s=v_hat, speed_uncertainty_m_s=sigma, speed_method=AXLE_SPACING, vehicle=vid,
                         vehicle_score=score, first_impact_s=min(first), **common)


def _final_speed(lay: AxleLayout, envs, band_envs, w, starts, rate, v_c, t0_c, gs, s: SpeedSettings):
    """The speed near v_c [m/s] and its channels' own estimates: (speed [m/s] where the weighted
    score of the sensors peaks, each matched with its own burst envelope gs[j]; ln V of every
    sensor × sub-band channel; their variances).

    The channels are the sub-band envelopes of every sensor, each with its own burst envelope (an
    adaptive fit at v_c, t0_c [samples] of its sensor): overlapping bursts interfere differently in
    each band, so the scatter of the channels shows what the model misses."""
    dln = math.log1p(s.fine_step)
    nf = int(round(s.sigma_span / s.fine_step))
    grid = v_c * np.exp(np.arange(-nf, nf + 1) * dln)
    grid = grid[(grid >= s.v_min_m_s) & (grid <= s.v_max_m_s)]
    lnv = np.log(grid)
    ns = len(envs)
    ref = int(np.argmax(w))
    R = np.full((ns, grid.size), -np.inf)
    T0 = np.full((ns, grid.size), np.nan)
    for j in [ref] + [j for j in range(ns) if j != ref]:
        T = _Templates(lay.x_m, grid, gs[j], rate)
        if j == ref:
            R[j], T0[j] = _correlate(envs[j], T, first=_lead(s, rate))
        else:
            c = np.where(np.isfinite(T0[ref]), T0[ref] + (starts[ref] - starts[j]) * rate, -1e9)
            d = s.max_delay_s * rate
            R[j], T0[j] = _correlate(envs[j], T, c - d, np.where(np.isfinite(T0[ref]), c + d, -2e9),
                                     first=_lead(s, rate))
    S = _combine(R, w)
    v_best = v_c
    if np.isfinite(S).any():
        i = int(np.argmax(S))
        dd, _, _ = _parabola(S, i)
        v_best = float(math.exp(lnv[i] + dd * dln))
    ests, var = [], []
    tol = 0.1 * rate
    for j in range(ns):
        if not np.isfinite(t0_c[j]):
            continue
        ok = np.isfinite(T0[j])
        for eb in band_envs[j]:
            fit = _adaptive_fit(eb, rate, lay.x_m, v_c, t0_c[j], s)
            g = fit["g"]
            if fit["r"] <= 0 or g.max() <= 0:
                continue
            g = np.maximum(g, 0.0) / g.max()
            T = _Templates(lay.x_m, grid, g, rate)
            r, t0 = _correlate(eb, T, np.where(ok, T0[j] - tol, -1e9), np.where(ok, T0[j] + tol, -2e9),
                               first=_lead(s, rate))
            est, v2 = _channel_estimate(eb, r, t0, grid, lnv, dln, g, rate, lay.x_m)
            if math.isfinite(v2):
                ests.append(est)
                var.append(v2)
    return v_best, np.array(ests), np.array(var)


def _channel_estimate(e, r, t0, grid, lnv, dln, g, rate, x_m):
    """One channel's speed (ln V) and variance from its score r(V) on the grid (t0 [samples] at each).

    The least-squares fit a·template + b has RSS(V) = N var(e) (1 − r(V)²) (t0 profiled out), so its
    profile-likelihood interval at k σ is where r(V)² ≥ r_max² − k² (1 − r_max²) / N_eff (N_eff the
    independent residual samples). σ is the half-width of the 2 σ interval over 2 — or, if wider,
    from the curvature at the peak; (NaN, inf) if the interval does not close on the grid (a flat
    score: no defined speed)."""
    h = 3                                         # curvature over ± 3 grid steps
    k = int(np.argmax(r))
    if k < h or k > grid.size - 1 - h or not np.all(np.isfinite(r[[k - h, k, k + h]])) or r[k] <= 0:
        return math.nan, math.inf
    a, b, c = r[k - h], r[k], r[k + h]
    den = a - 2 * b + c
    if den >= 0:
        return math.nan, math.inf
    d = 0.5 * (a - c) / den
    mod = _model(e.size, rate, x_m, grid[k], g, t0[k])
    A = np.column_stack([mod, np.ones_like(mod)])
    resid = e - A @ np.linalg.lstsq(A, e, rcond=None)[0]
    n_eff = _n_eff(resid)
    rb = min(b, 0.999)
    thr = rb ** 2 - 4.0 * (1.0 - rb ** 2) / n_eff            # the 2 σ contour of r²
    rr = np.where(np.isfinite(r), r, -1.0)
    above = np.sign(rr) * rr ** 2 >= thr
    lo, hi = k, k
    while lo > 0 and above[lo - 1]:
        lo -= 1
    while hi < grid.size - 1 and above[hi + 1]:
        hi += 1
    if lo == 0 or hi == grid.size - 1:
        return math.nan, math.inf
    var_profile = ((hi - lo + 1) * dln / 4.0) ** 2
    var_curv = (1.0 - rb ** 2) / (n_eff * rb * (-den / (h * dln) ** 2))
    return float(lnv[k] + d * h * dln), max(var_profile, var_curv, (0.25 * dln) ** 2)
