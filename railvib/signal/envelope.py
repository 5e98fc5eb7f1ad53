"""Zero-phase filtering and the Hilbert envelope, for many records of one design.

- :func:`sosfiltfilt`: scipy.signal.sosfiltfilt with its defaults (odd extension of 3·ntaps
  samples, the steady-state initial conditions scaled by the first sample of each pass), with the
  initial conditions of a design computed once per process (scipy solves for them on every call).
  The same operations in the same order: the result equals scipy's bit for bit (tested).
- :func:`analytic_power`: |x + i·H(x)|² of real records, H the Hilbert transform, by a real FFT of
  the record's own length (as scipy.signal.hilbert, to round-off, at half its cost).
"""
from __future__ import annotations

import numpy as np
from scipy import fft as sp_fft
from scipy import signal

from railvib.signal.designed import designed_once


@designed_once
def _zi(sos_bytes: bytes, n_sections: int) -> np.ndarray:
    """scipy.signal.sosfilt_zi of the sections given by their bytes (a hashable key)."""
    return signal.sosfilt_zi(np.frombuffer(sos_bytes).reshape(n_sections, 6))


def sosfiltfilt(sos, x, axis: int = -1) -> np.ndarray:
    """Forward-backward filter of x along ``axis`` (scipy.signal.sosfiltfilt, padtype "odd",
    default padlen); ValueError if x is not longer than the padding."""
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    nsec = sos.shape[0]
    ntaps = 2 * nsec + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    pad = 3 * ntaps
    if x.shape[-1] <= pad:
        raise ValueError(f"the record ({x.shape[-1]} samples) must be longer than the filter's padding ({pad})")
    ext = np.concatenate([2 * x[..., :1] - x[..., pad:0:-1], x, 2 * x[..., -1:] - x[..., -2:-pad - 2:-1]], axis=-1)
    zi = _zi(sos.tobytes(), nsec).reshape((nsec,) + (1,) * (x.ndim - 1) + (2,))
    y, _ = signal.sosfilt(sos, ext, axis=-1, zi=zi * ext[..., :1])
    y, _ = signal.sosfilt(sos, y[..., ::-1], axis=-1, zi=zi * y[..., -1:])
    return np.moveaxis(y[..., ::-1][..., pad:-pad], -1, axis)


def analytic_power(x, axis: int = -1) -> np.ndarray:
    """|x + i·H(x)|² along ``axis`` [unit²]: x² plus the square of its Hilbert transform, the
    transform from a real FFT of the record's own length (DC and Nyquist lines set to zero)."""
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    n = x.shape[-1]
    spec = sp_fft.rfft(x, axis=-1)
    spec *= -1j
    spec[..., 0] = 0.0
    if n % 2 == 0:
        spec[..., -1] = 0.0
    h = sp_fft.irfft(spec, n, axis=-1)
    return np.moveaxis(x * x + h * h, -1, axis)
