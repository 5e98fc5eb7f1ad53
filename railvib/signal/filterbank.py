"""A bank of IIR band filters over many channels at once, reduced as it runs.

For each band (a cascade of biquads, scipy's ``sos`` layout) and each channel the filtered signal y
is never stored: one pass gives the mean of y² over a span of samples (an interval r.m.s.) and the
maximum of its exponential running mean square (the running r.m.s. of DIN 45669-1 / DIN 4150-2,
coefficient ``a = exp(-1 / (fs τ))``). The recursions are those of ``scipy.signal.sosfilt``
(transposed direct form II) and ``scipy.signal.lfilter([1 − a], [1, −a], y²)``, operation by
operation; only the interval mean is summed in sample order (not pairwise), which changes it in the
last bits. The channels are the inner loop, which the compiler vectorises.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def _bank_kernel(xt, coef, nch, a, span0, span1, sum_sq, max_ms):  # pragma: no cover - compiled
    """xt [n, channel]; coef [section, 5, lane] (b0, b1, b2, a1, a2 of band b for lane b·nch + c);
    span0/span1 [lane] sample range of the interval; out [lane]: Σ y² over the span, the maximum
    running mean square. Every band of every channel is a lane of one vectorised loop."""
    n = xt.shape[0]
    ns, _k, nl = coef.shape
    one_minus_a = 1.0 - a
    z0 = np.zeros((ns, nl))
    z1 = np.zeros((ns, nl))
    y = np.empty(nl)
    ms = np.zeros(nl)
    acc = np.zeros(nl)
    mx = np.zeros(nl)
    for t in range(n):
        row = xt[t]
        for lane0 in range(0, nl, nch):
            for c in range(nch):
                y[lane0 + c] = row[c]
        for s in range(ns):
            b0, b1, b2, a1, a2 = coef[s, 0], coef[s, 1], coef[s, 2], coef[s, 3], coef[s, 4]
            zs0, zs1 = z0[s], z1[s]
            for i in range(nl):
                x = y[i]
                out = b0[i] * x + zs0[i]
                zs0[i] = b1[i] * x - a1[i] * out + zs1[i]
                zs1[i] = b2[i] * x - a2[i] * out
                y[i] = out
        for i in range(nl):
            y2 = y[i] * y[i]
            m2 = one_minus_a * y2 + a * ms[i]
            ms[i] = m2
            mx[i] = m2 if m2 > mx[i] else mx[i]
            acc[i] += y2 if span0[i] <= t < span1[i] else 0.0
    for i in range(nl):
        sum_sq[i] = acc[i]
        max_ms[i] = mx[i]


def band_mean_squares(x, sos_bands, a: float, spans):
    """Per band and channel: the mean of y² over the channel's span and the maximum of y²'s running
    mean (y: the channel through the band's biquads, from rest) [unit²].

    x [n_channels, n]; sos_bands [n_bands, n_sections, 6]; a the running mean's coefficient
    exp(-1 / (fs τ)); spans [(start, stop)] samples, one per channel. Returns (interval [n_bands,
    n_channels], maximum [n_bands, n_channels]); an empty span gives NaN.
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    sos = np.ascontiguousarray(sos_bands, dtype=np.float64)
    if sos.ndim != 3 or sos.shape[2] != 6:
        raise ValueError(f"sos_bands: expected [bands, sections, 6], got shape {sos.shape}")
    nch = x.shape[0]
    if len(spans) != nch:
        raise ValueError(f"spans: expected one (start, stop) per channel ({nch}), got {len(spans)}")
    s0 = np.array([max(int(a_), 0) for a_, _ in spans], dtype=np.int64)
    s1 = np.array([min(int(b_), x.shape[1]) for _, b_ in spans], dtype=np.int64)
    nb = sos.shape[0]
    sum_sq = np.zeros(nb * nch)
    max_ms = np.zeros(nb * nch)
    if nb and x.shape[1]:
        # lane b·nch + c: band b on channel c; coefficients per lane (b0, b1, b2, a1, a2)
        coef = np.ascontiguousarray(np.repeat(sos[:, :, [0, 1, 2, 4, 5]], nch, axis=0).transpose(1, 2, 0))
        _bank_kernel(np.ascontiguousarray(x.T), coef, nch, float(a), np.tile(s0, nb), np.tile(s1, nb), sum_sq, max_ms)
    sum_sq, max_ms = sum_sq.reshape(nb, nch), max_ms.reshape(nb, nch)
    count = (s1 - s0).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        interval = np.where(count > 0, sum_sq / count, np.nan)
    return interval, max_ms
