"""The frequency of a vibration peak, which sets DIN 4150-3's frequency-dependent guideline value.

Pure functions over arrays of velocity samples (any unit, the result in Hz):

- :func:`peak_half_cycle`: from the half cycle that holds a peak (its zero crossings; sign flips
  of noise around a burst's start from rest do not count), and whether that half cycle has ended.
- :func:`flank_frequency_hz`: from the rising flank of a half cycle whose peak has not come yet,
  the frequency of the sine that the flank follows; NaN where the flank does not bend as a sine.

A live monitor judges a chunk when it ends. When a half cycle is still rising at the chunk's last
sample, its end (and the peak) are in the next chunk; the quarter period from its start to the
last sample is only an upper bound on the frequency (the guideline value it gives is too high,
so an exceedance waits a chunk). The flank's own curvature
gives the frequency of a sine now: for a sine of angular frequency ω sampled every Δ,
``x[i-L] + x[i+L] = 2 cos(ωLΔ) x[i]`` for any amplitude and phase (linear prediction, as in
Prony's method), so ``cos(ωLΔ)`` is the least-squares ratio over the flank; a few Gauss-Newton
steps then give the least-squares sine ``a·sin(ωt) + b·cos(ωt)`` of the flank (the estimate that
noise disturbs least).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

NOISE_FRACTION = 0.01     # sign flips below this fraction of the peak do not end its half cycle
MIN_FLANK_SAMPLES = 8
MIN_ARC_RAD = 0.35        # the fitted sine's phase at the flank's end at least this [rad]
MAX_RESIDUAL = 0.03       # RMS misfit of the fitted sine, as a fraction of the flank's largest |x|
GAUSS_NEWTON_STEPS = 3    # refinements of the linear-prediction estimate (the least-squares sine)
MIN_F_RATIO = 20.0        # (RSS_line − RSS_sine) / (RSS_sine / (n − 3)): the bend is no noise
START_TOLERANCE = 0.15    # the fitted sine's zero vs the half cycle's start, in its quarter periods
RECENT_FRACTION = 0.25    # recent half cycles that count: |x| up to this fraction of the peak
RECENT_AGREEMENT = 0.7    # the flank's frequency at least this × their median frequency
UPPER_FLANK = 0.25        # the fit takes the flank from where |x| stays above this fraction of its last |x|


def _bound(y: np.ndarray, i: int, j: int, eps: float) -> float:
    """Fractional position where the half cycle of y (> 0 at j) begins or ends between samples i
    and j = i ± 1, y[i] < eps: its zero crossing, or, where y has been inside the noise band
    (0, eps) since, the level eps's crossing extrapolated to 0 along its slope."""
    a, b = y[i], y[j]
    t_eps = i + (j - i) * (eps - a) / (b - a)
    t_lin = t_eps - (j - i) * eps / (b - a)       # the straight line through (i, a), (j, b) at 0
    step = -1 if j > i else 1                     # away from the half cycle
    m = i
    while 0 <= m < y.size and y[m] > 0.0:
        m += step
    if not 0 <= m < y.size:
        return t_lin
    n = m - step                                  # y[m] <= 0 < y[n]: the zero crossing between them
    t_zero = m + (n - m) * (-y[m]) / (y[n] - y[m])
    return max(t_zero, t_lin) if j > i else min(t_zero, t_lin)


def recent_half_cycle_hz(x: np.ndarray, fs_hz: float, min_peak: float) -> np.ndarray:
    """1 / (2 × half period) [Hz] of x's complete half cycles (between zero crossings) whose |x| reaches ``min_peak``."""
    pos = x >= 0
    cross = np.flatnonzero(pos[1:] != pos[:-1])
    if cross.size < 2:
        return np.zeros(0)
    a, b = x[cross], x[cross + 1]
    t = cross + a / (a - b)
    peaks = np.maximum.reduceat(np.abs(x), cross + 1)[:-1]
    keep = peaks >= min_peak
    return fs_hz / (2.0 * np.diff(t)[keep])


def peak_half_cycle(x: np.ndarray, k: int, fs_hz: float, noise: float = NOISE_FRACTION) -> tuple[float, bool]:
    """(frequency [Hz], whether the half cycle ends in x) of the peak x[k]: 1 / (2 × the half
    period that holds it) (NaN: none).

    The half period runs between the zero crossings around the peak, except that sign flips
    smaller than ``noise`` × |x[k]| do not end a half cycle: where the signal stayed within that
    band before (after) the half cycle, its bound is where its flank, extended along its slope at
    the band's edge, meets 0 (noise before a burst from rest would lengthen its first half cycle).
    Only the start in x: if k is x's last sample (the half cycle still rising), the flank's sine
    (:func:`flank_frequency_hz`) where the flank follows one and the signal's recent half cycles
    of at least :data:`RECENT_FRACTION` of the peak, if any, are not much shorter (their median
    frequency at most 1 / :data:`RECENT_AGREEMENT` of it: a broadband signal's flank bends like a
    slower sine than its half cycles are), else 1 / (4 × the rise to k). Only
    the end: 1 / (4 × the fall from k).
    """
    if not 0 <= k < x.size:
        return math.nan, False
    peak = abs(float(x[k]))
    if not peak > 0.0:
        return math.nan, False
    y = x * (1.0 if x[k] > 0 else -1.0)
    eps = noise * peak
    outside = y < eps
    before = np.flatnonzero(outside[:k])
    after = np.flatnonzero(outside[k:])
    t_a = _bound(y, before[-1], before[-1] + 1, eps) if before.size else None
    t_b = _bound(y, k + after[0], k + after[0] - 1, eps) if after.size else None
    if t_a is not None and t_b is not None:
        return fs_hz / (2.0 * max(t_b - t_a, 1e-9)), True
    if t_a is not None:
        if k == x.size - 1:
            f = flank_frequency_hz(x[before[-1] + 1:], fs_hz, start_s=(t_a - before[-1] - 1) / fs_hz)
            seen = recent_half_cycle_hz(x[:before[-1] + 1], fs_hz, RECENT_FRACTION * peak)
            if math.isfinite(f) and not (seen.size and f < RECENT_AGREEMENT * float(np.median(seen))):
                return f, False
        return fs_hz / (4.0 * max(k - t_a, 1e-9)), False
    if t_b is not None:
        return fs_hz / (4.0 * max(t_b - k, 1e-9)), True
    return math.nan, False


@njit(cache=True, nogil=True)
def _sine_fit(x, fs_hz, lag, steps):  # pragma: no cover - compiled
    """Least-squares sine a·sin(ωt) + b·cos(ωt) of x (t = i / fs_hz) → (ω [rad/s], a, b, RMS misfit);
    ω NaN where x does not oscillate. Start: cos(ω·lag/fs) from x[i-lag] + x[i+lag] = 2 cos(·) x[i];
    then ``steps`` Gauss-Newton steps in (a, b, ω)."""
    n = x.size
    num = 0.0
    den = 0.0
    for i in range(lag, n - lag):
        num += x[i] * (x[i - lag] + x[i + lag])
        den += 2.0 * x[i] * x[i]
    if not den > 0.0:
        return np.nan, 0.0, 0.0, np.inf
    c = num / den
    if not (-1.0 < c < 1.0):                   # no oscillation (a ramp gives 1, growth above)
        return np.nan, 0.0, 0.0, np.inf
    w = np.arccos(c) * fs_hz / lag
    a = 0.0
    b = 0.0
    m = np.zeros((3, 3))
    r = np.zeros(3)
    for it in range(steps + 2):
        # the normal equations: of (a, b) at the first and last pass, of the Gauss-Newton step between
        full = 0 < it < steps + 1
        m[:, :] = 0.0
        r[:] = 0.0
        for i in range(n):
            t = i / fs_hz
            sn, co = np.sin(w * t), np.cos(w * t)
            res = x[i] - a * sn - b * co if full else x[i]
            j0, j1, j2 = sn, co, t * (a * co - b * sn)
            m[0, 0] += j0 * j0
            m[0, 1] += j0 * j1
            m[1, 1] += j1 * j1
            r[0] += j0 * res
            r[1] += j1 * res
            if full:
                m[0, 2] += j0 * j2
                m[1, 2] += j1 * j2
                m[2, 2] += j2 * j2
                r[2] += j2 * res
        m[1, 0], m[2, 0], m[2, 1] = m[0, 1], m[0, 2], m[1, 2]
        if full:
            det = (m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]) - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
                   + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]))
            if not abs(det) > 0.0:
                return np.nan, 0.0, 0.0, np.inf
            d = np.linalg.solve(m, r)
            if not (np.isfinite(d[0]) and np.isfinite(d[1]) and np.isfinite(d[2])) or w + d[2] <= 0.0:
                return np.nan, 0.0, 0.0, np.inf
            a, b, w = a + d[0], b + d[1], w + d[2]
        else:
            det = m[0, 0] * m[1, 1] - m[0, 1] * m[0, 1]
            if not det > 0.0:
                return np.nan, 0.0, 0.0, np.inf
            a = (r[0] * m[1, 1] - r[1] * m[0, 1]) / det
            b = (r[1] * m[0, 0] - r[0] * m[0, 1]) / det
    ss = 0.0
    for i in range(n):
        t = i / fs_hz
        e = a * np.sin(w * t) + b * np.cos(w * t) - x[i]
        ss += e * e
    return w, a, b, np.sqrt(ss / n)


def flank_frequency_hz(flank: np.ndarray, fs_hz: float, start_s: float = 0.0) -> float:
    """Frequency [Hz] of the sine that a rising flank follows; NaN where it does not follow one.

    ``flank``: the samples of one half cycle from its start (one sign), the largest |x| last;
    ``start_s`` (≤ 0): the half cycle's start relative to the first sample [s] (its zero crossing).
    The sine is fitted to the flank's upper part (from where |x| stays above :data:`UPPER_FLANK`
    of the last |x|): near its crossing a half cycle carries more of the other components (noise,
    the onset of a burst) than of its own. The estimate stands only where the fitted sine
    ``a·sin(ωt) + b·cos(ωt)`` (:func:`_sine_fit`)

    - misfits by at most :data:`MAX_RESIDUAL` of the largest |x| (RMS);
    - bends: it explains the flank better than a straight line by the F ratio :data:`MIN_F_RATIO`
      (a triangle's straight flank fits a sine of any low frequency);
    - is at a phase in (:data:`MIN_ARC_RAD`, π/2) at the last sample: positive, rising, curvature seen;
    - began where the half cycle began: its zero before the flank is within :data:`START_TOLERANCE`
      of its quarter period from ``start_s`` (a flank of noise or of a forced response bends
      like a slower sine than the one its half cycle is).
    """
    x = np.asarray(flank, dtype=float)
    if x.size == 0 or not np.all(np.isfinite(x)) or x[-1] == 0.0:
        return math.nan
    x = x * (1.0 if x[-1] > 0 else -1.0)
    low = np.flatnonzero(x < UPPER_FLANK * x[-1])
    if low.size:
        start_s -= (low[-1] + 1) / fs_hz
        x = x[low[-1] + 1:]
    n = x.size
    if n < MIN_FLANK_SAMPLES:
        return math.nan
    w, a, b, rms = _sine_fit(x, fs_hz, n // 3, GAUSS_NEWTON_STEPS)
    if not (math.isfinite(w) and rms <= MAX_RESIDUAL * float(np.max(x))):
        return math.nan
    t = np.arange(n) / fs_hz
    line = np.polyval(np.polyfit(t, x, 1), t) - x
    rss_line, rss_sine = float(line @ line), rms * rms * n
    if rss_line - rss_sine < MIN_F_RATIO * rss_sine / max(n - 3, 1) or rss_line <= 0.0:
        return math.nan
    t_end = (n - 1) / fs_hz
    phase = (w * t_end + math.atan2(b, a)) % (2.0 * math.pi)     # of R·sin(ωt + φ), R > 0
    if not MIN_ARC_RAD <= phase < math.pi / 2:
        return math.nan
    t_zero = t_end - phase / w
    if abs(t_zero - start_s) > START_TOLERANCE * (math.pi / 2) / w:
        return math.nan
    return w / (2.0 * math.pi)
