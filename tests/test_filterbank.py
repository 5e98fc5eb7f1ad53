"""The filter bank against scipy's filters, and a closed form."""
import math

import numpy as np
import pytest
from scipy import signal

from railvib.signal.filterbank import band_mean_squares
from railvib.standards import din45672_2 as d

FS = 2048.0


def scipy_bank(x, sos_bands, a, spans):
    """The same reduction with scipy.signal: sosfilt per band and channel, lfilter for the running mean."""
    interval = np.empty((len(sos_bands), x.shape[0]))
    maximum = np.empty_like(interval)
    for b, sos in enumerate(sos_bands):
        for c, row in enumerate(x):
            y = signal.sosfilt(sos, row)
            s0, s1 = spans[c]
            interval[b, c] = np.mean(y[s0:s1] ** 2) if s1 > s0 else np.nan
            maximum[b, c] = np.max(signal.lfilter([1 - a], [1, -a], y * y))
    return interval, maximum


def test_bank_equals_scipy_sosfilt_and_lfilter_on_noise():
    rng = np.random.default_rng(61260)
    x = 1e-4 * rng.standard_normal((5, 6000))
    sos = np.array([d.third_octave_sos(fc, FS) for fc in d.third_octave_bands(FS).values()])
    spans = [(0, 6000), (100, 2100), (5000, 9000), (3000, 3000), (1, 2)]
    a = math.exp(-1 / (FS * 0.125))
    got = band_mean_squares(x, sos, a, spans)
    want = scipy_bank(x, sos, a, [(s0, min(s1, 6000)) for s0, s1 in spans])
    for g, w in zip(got, want):
        assert np.array_equal(np.isnan(g), np.isnan(w))
        np.testing.assert_allclose(g[~np.isnan(g)], w[~np.isnan(w)], rtol=1e-12, atol=0)


def test_bank_of_a_sine_at_a_band_centre_gives_its_mean_square():
    """A sine of amplitude A at the centre of a Butterworth band (gain 1 there): the interval mean
    square after the transient is A²/2, the running mean square's maximum A²/2 (1 ± its ripple)."""
    fc = d.THIRD_OCTAVES_HZ[63]
    t = np.arange(int(6 * FS)) / FS
    x = 2e-3 * np.sin(2 * np.pi * fc * t)
    sos = d.third_octave_sos(fc, FS)[None]
    interval, maximum = band_mean_squares(x[None], sos, math.exp(-1 / (FS * 0.125)), [(int(2 * FS), int(6 * FS))])
    assert interval[0, 0] == pytest.approx(2e-6, rel=2e-3)
    assert maximum[0, 0] == pytest.approx(2e-6, rel=0.02)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="sos_bands"):
        band_mean_squares(np.zeros((1, 10)), np.zeros((3, 6)), 0.9, [(0, 10)])
    with pytest.raises(ValueError, match="spans"):
        band_mean_squares(np.zeros((2, 10)), np.zeros((1, 1, 6)), 0.9, [(0, 10)])
