"""Predicted receiver velocity of a passage: v(t) = IDFT(M(f) · DFT(F_dyn(t))) (seed 001 eq. 5–6).

F_dyn is the dynamic part of the wheel/rail force at the defect — the sum over wheelsets of
F_w(t) − F_w,static: the quasi-static load moves with the vehicle and is neglected (seed 001 §4).
The mobility is interpolated (real and imaginary parts) onto the DFT grid and band-limited to
``band_hz`` (default: the band where the coherence is good) with cosine tapers of ``taper_hz``;
the record is zero-padded by the mobility's window so that the circular convolution cannot
wrap the response of the last impacts onto the first.
"""
from __future__ import annotations

import numpy as np
from scipy import fft as sfft

from railvib.prediction.mobility import Mobility


def _taper(f, lo, hi, width):
    w = np.ones_like(f)
    w[f < lo - width] = 0.0
    w[f > hi + width] = 0.0
    rise = (f >= lo - width) & (f < lo)
    w[rise] = 0.5 * (1 - np.cos(np.pi * (f[rise] - (lo - width)) / width))
    fall = (f > hi) & (f <= hi + width)
    w[fall] = 0.5 * (1 + np.cos(np.pi * (f[fall] - hi) / width))
    return w


def predict_velocity(mob: Mobility, force_n, fs_hz: float, static_n=None, band_hz=None,
                     taper_hz: float = 2.0) -> np.ndarray:
    """Velocity [m/s] at every receiver of ``mob``, shape [n_receivers, n], at the force's rate.

    force_n [n_wheelsets, n] or [n] [N]; static_n: the static load per wheelset [N] (default: the
    first sample of each history); band_hz: (f_lo, f_hi) [Hz] or None for the coherent band.
    """
    F = np.atleast_2d(np.asarray(force_n, dtype=float))
    static = F[:, :1] if static_n is None else np.asarray(static_n, dtype=float).reshape(-1, 1)
    dyn = (F - static).sum(axis=0)
    n = dyn.size
    pad = int(np.ceil(fs_hz / (mob.frequency_hz[1] - mob.frequency_hz[0])))  # one mobility window
    n_fft = sfft.next_fast_len(n + pad)
    spec = sfft.rfft(dyn, n_fft)
    f = sfft.rfftfreq(n_fft, 1.0 / fs_hz)
    out = np.empty((mob.values.shape[0], n))
    for r in range(mob.values.shape[0]):
        lo, hi = band_hz if band_hz is not None else mob.valid_band_hz(r)
        if not np.isfinite(lo):
            raise ValueError(f"receiver {mob.receivers[r]}: no band with coherence >= {mob.coherence_min}")
        hi = min(hi, mob.frequency_hz[-1], fs_hz / 2 - taper_hz)
        m = (np.interp(f, mob.frequency_hz, mob.values[r].real, right=0.0)
             + 1j * np.interp(f, mob.frequency_hz, mob.values[r].imag, right=0.0))
        out[r] = sfft.irfft(m * _taper(f, lo, hi, taper_hz) * spec, n_fft)[:n]
    return out
