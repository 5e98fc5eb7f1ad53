"""Anti-aliased resampling to an exact output rate (SI: s, Hz): the one force resampler of
``railvib simulate --sample-rate-hz``, the ``simulator`` node and ``railvib predict``.

Output samples sit exactly at t_k = t0 + k / fs_out (k = 0 … N−1, the last one not after the last
input sample) for any ratio fs_in / fs_out — no rational approximation of the ratio. With
f_ref = min(fs_in, fs_out) (the new Nyquist is f_ref / 2 when downsampling):

- pass band 0 … PASS_FRACTION · f_ref (0.8 × the new Nyquist): gain 1 within 1e-5 (measured 4.5e-6);
- stop band from STOP_FRACTION · f_ref (the new Nyquist) on: at least 110 dB down (measured
  119.9 dB at its edge, 122 dB beyond), so nothing aliases into the output above −110 dB;
- linear phase (no delay); the impulse response reaches ±support_s (19 ms at 2048 Hz from 25 kHz):
  like any sharp low-pass, a step rings (Gibbs: 9 % next to it, 1 % 2 ms and 0.07 % 10 ms
  before it), nothing earlier than support_s before it;
- a constant is reproduced exactly, so the mean (∫F dt) is conserved (to the stop band residual
  at fs_out, < 1e-6 of an impact's impulse).

Two stages, both Kaiser-windowed sincs (β from STOP_BAND_DB): a zero-phase FIR low-pass at the
input rate with the bands above, then band-limited interpolation of that low-passed signal at the
exact output times (pass band up to the first stage's, stop band from the first image
fs_in − STOP_FRACTION · f_ref; a few taps per output at the ~12:1 ratios of the simulator), each
output normalised by the sum of its taps. Beyond the record the signal is taken as its first and
last sample, and the first sample is taken out before filtering and added back, so the record's
edges (a force history starts at the static load) are no steps and do not ring.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import signal, special

PASS_FRACTION = 0.4    # pass band edge / f_ref
STOP_FRACTION = 0.5    # stop band edge / f_ref: the new Nyquist
STOP_BAND_DB = 120.0   # Kaiser design attenuation (measured ≥ 119 dB; documented ≥ 110 dB)
_BETA = 0.1102 * (STOP_BAND_DB - 8.7)
#: half length of the low-pass impulse response in units of 1 / f_ref (Kaiser's estimate)
HALF_WIDTH = (STOP_BAND_DB - 7.95) / (2.285 * 2 * math.pi * (STOP_FRACTION - PASS_FRACTION)) / 2


def check_rate(fs_hz, what: str = "sample rate") -> float:
    """fs_hz as a float > 0, or ValueError naming ``what``."""
    try:
        fs = float(fs_hz)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number of Hz > 0, got {fs_hz!r}") from None
    if not (math.isfinite(fs) and fs > 0):
        raise ValueError(f"{what} must be a finite number of Hz > 0, got {fs_hz!r}")
    return fs


def passband_hz(fs_in: float, fs_out: float) -> float:
    """Upper edge [Hz] of the flat pass band of a resampling from fs_in to fs_out [Hz]."""
    return PASS_FRACTION * min(fs_in, fs_out)


def support_s(fs_in: float, fs_out: float) -> float:
    """Half length [s] of the resampler's impulse response: how far an input sample reaches."""
    f_ref = min(fs_in, fs_out)
    return HALF_WIDTH / f_ref + (_stage2(fs_in, f_ref)[1] + 1) / fs_in


def _kaiser_sinc(s, fc, half):
    """sinc(2 fc s) · Kaiser(s / half), zero for |s| ≥ half (s, half in samples, fc in cycles/sample)."""
    u = np.asarray(s, dtype=float) / half
    inside = np.abs(u) < 1.0
    w = special.i0(_BETA * np.sqrt(np.where(inside, 1.0 - u * u, 0.0))) / special.i0(_BETA)
    return np.sinc(2.0 * fc * s) * np.where(inside, w, 0.0)


def _stage2(fs_in, f_ref):
    """Interpolator (cut-off [cycles/input sample], half length [input samples]): flat up to
    PASS_FRACTION·f_ref, stop band from the first image of the low-passed band."""
    lo = PASS_FRACTION * f_ref / fs_in
    hi = 1.0 - STOP_FRACTION * f_ref / fs_in
    half = (STOP_BAND_DB - 7.95) / (2.285 * 2 * math.pi * (hi - lo)) / 2
    return 0.5 * (lo + hi), half


def resample(x, fs_in: float, fs_out: float, t0_s: float = 0.0):
    """(time [s] of the output samples, x resampled) for x [..., n] sampled at fs_in [Hz] from t0_s [s].

    The output [..., N] is at exactly fs_out [Hz] (t0_s + k / fs_out), low-passed as described in the
    module docstring; fs_out == fs_in returns a copy unchanged. ValueError for a rate that is not a
    finite number > 0 or fewer than 2 input samples.
    """
    fs_in = check_rate(fs_in, "input sample rate")
    fs_out = check_rate(fs_out, "output sample rate")
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    if n < 2:
        raise ValueError(f"resampling needs at least 2 samples, got {n}")
    if fs_out == fs_in:
        return t0_s + np.arange(n) / fs_out, x.copy()
    shape = x.shape[:-1]
    x2 = x.reshape(-1, n)
    ratio = fs_in / fs_out                       # input samples per output sample
    n_out = int(math.floor((n - 1) / ratio * (1 + 1e-12))) + 1
    f_ref = min(fs_in, fs_out)
    fc1, half1 = 0.5 * (PASS_FRACTION + STOP_FRACTION) * f_ref / fs_in, HALF_WIDTH * fs_in / f_ref
    fc2, half2 = _stage2(fs_in, f_ref)
    m1 = int(math.floor(half1))
    h1 = _kaiser_sinc(np.arange(-m1, m1 + 1), fc1, half1)
    h1 /= h1.sum()
    m2 = int(math.ceil(half2))
    base = x2[:, :1]
    pad = m1 + m2 + 2
    # beyond the record: its first sample (0 after taking it out) and its last one
    d = np.pad(x2 - base, ((0, 0), (pad, pad)), mode="edge")
    low = signal.oaconvolve(d, h1[None, :], mode="same", axes=1)
    pos = pad + np.arange(n_out) * ratio        # output positions in (padded) input samples
    first = np.floor(pos).astype(np.int64) - m2 + 1
    idx = first[:, None] + np.arange(2 * m2)[None, :]
    w = _kaiser_sinc(pos[:, None] - idx, fc2, half2)
    w /= w.sum(axis=1, keepdims=True)
    y = base + np.einsum("rkj,kj->rk", low[:, idx], w)
    return t0_s + np.arange(n_out) / fs_out, y.reshape(*shape, n_out)
