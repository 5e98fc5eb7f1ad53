"""The frequency of a vibration peak, which sets DIN 4150-3's frequency-dependent guideline value.

Pure functions over arrays of velocity samples (any unit, the result in Hz):

- :func:`local_frequency_hz`: from the half cycle that holds a peak (its crossings of a small
  fraction of the peak, which noise does not move as it moves the zero crossings of a burst
  starting from rest).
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

CROSSING_LEVEL = 0.1      # a half cycle is where |x| stays above this fraction of its peak
MIN_FLANK_SAMPLES = 8
MIN_ARC_RAD = 0.35        # the flank must bend: a ramp (a sine of ~0 Hz seen for a short arc) is no estimate
MAX_RESIDUAL = 0.03       # RMS misfit of the fitted sine, as a fraction of the flank's largest |x|
GAUSS_NEWTON_STEPS = 3    # refinements of the linear-prediction estimate (the least-squares sine)
UPPER_FLANK = 0.25        # the fit takes the flank from where |x| stays above this fraction of its last |x|


def _level_crossing(y: np.ndarray, i: int, level: float) -> float:
    """Fractional sample position where y passes ``level`` between samples i and i+1."""
    a, b = y[i], y[i + 1]
    return i + ((level - a) / (b - a) if a != b else 0.0)


def local_frequency_hz(x: np.ndarray, k: int, fs_hz: float, level: float = CROSSING_LEVEL) -> float:
    """Dominant frequency at the peak x[k] [Hz], from the half cycle that holds it (NaN: none).

    The half cycle is where x keeps the peak's sign above ``level`` × |x[k]|, so that noise
    flipping the sign around a burst's start from rest does not lengthen it; for a sine the time
    above the level is (π − 2·asin(level))/ω, which turns its duration into the frequency (the zero
    crossings' half period as the level goes to 0). Both ends in x: that duration. Only its start:
    if k is x's last sample (the half cycle still rising), the flank's sine
    (:func:`flank_frequency_hz`) where the flank bends as one, else the rise from the start to k
    taken as the sine's (π/2 − asin(level))/ω. Only its end: the fall from k likewise.
    """
    peak = abs(float(x[k]))
    if not peak > 0.0:
        return math.nan
    y = x * (1.0 if x[k] > 0 else -1.0)
    h = level * peak
    outside = y < h
    before = np.flatnonzero(outside[:k])
    after = np.flatnonzero(outside[k:])
    if before.size == 0 and after.size == 0:
        return math.nan
    rise = math.pi / 2 - math.asin(level)     # phase from the level to the peak [rad]
    t_a = _level_crossing(y, before[-1], h) if before.size else None
    t_b = _level_crossing(y, k + after[0] - 1, h) if after.size else None
    if t_a is not None and t_b is not None:
        return fs_hz * 2 * rise / (2 * math.pi * max(t_b - t_a, 1e-9))
    if t_a is not None:
        if k == x.size - 1:
            f = flank_frequency_hz(x[before[-1] + 1:], fs_hz, start_s=(t_a - before[-1] - 1) / fs_hz)
            if math.isfinite(f):
                return f
        return fs_hz * rise / (2 * math.pi * max(k - t_a, 1e-9))
    return fs_hz * rise / (2 * math.pi * max(t_b - k, 1e-9))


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
        k = 3 if full else 2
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
    ``start_s`` (≤ 0): the start's time relative to the first sample [s].
    The sine is fitted to the flank's upper part (from where |x| stays above :data:`UPPER_FLANK`
    of the last |x|): near its crossing a half cycle carries more of the other components (noise,
    the onset of a burst) than of its own. The estimate stands when the fitted sine
    ``a·sin(ωt) + b·cos(ωt)`` (:func:`_sine_fit`) misfits by at most :data:`MAX_RESIDUAL` of the
    largest |x| (RMS), is still rising at the last sample, and has turned by at least
    :data:`MIN_ARC_RAD` since the start (so the curvature was seen).
    """
    x = np.asarray(flank, dtype=float)
    if x.size == 0 or not np.all(np.isfinite(x)):
        return math.nan
    low = np.flatnonzero(np.abs(x) < UPPER_FLANK * abs(x[-1]))
    if low.size:
        start_s -= (low[-1] + 1) / fs_hz
        x = x[low[-1] + 1:]
    n = x.size
    if n < MIN_FLANK_SAMPLES:
        return math.nan
    w, a, b, rms = _sine_fit(x, fs_hz, n // 3, GAUSS_NEWTON_STEPS)
    if not (math.isfinite(w) and rms <= MAX_RESIDUAL * float(np.max(np.abs(x)))):
        return math.nan
    t_end = (n - 1) / fs_hz
    slope = w * (a * math.cos(w * t_end) - b * math.sin(w * t_end))
    value = a * math.sin(w * t_end) + b * math.cos(w * t_end)
    if slope * value <= 0.0 or w * (t_end - start_s) < MIN_ARC_RAD:
        return math.nan
    return w / (2.0 * math.pi)
