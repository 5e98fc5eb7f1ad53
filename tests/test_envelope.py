"""Zero-phase filtering and the Hilbert envelope against scipy.signal and a closed form."""
import numpy as np
import pytest
from scipy import signal

from railvib.signal.envelope import analytic_power, sosfiltfilt

FS = 2048.0


@pytest.mark.parametrize("n", [200, 27001, 4096])
def test_sosfiltfilt_equals_scipy_bit_for_bit(n):
    x = np.random.default_rng(n).standard_normal((3, n))
    for sos in (signal.butter(4, [22, 45], "bandpass", fs=FS, output="sos"),
                signal.butter(2, 25.0, "lowpass", fs=FS, output="sos")):
        assert np.array_equal(sosfiltfilt(sos, x, axis=1), signal.sosfiltfilt(sos, x, axis=1))
        assert np.array_equal(sosfiltfilt(sos, x[0]), signal.sosfiltfilt(sos, x[0]))
        assert np.array_equal(sosfiltfilt(sos, x.T, axis=0), signal.sosfiltfilt(sos, x.T, axis=0))
    with pytest.raises(ValueError, match="longer than the filter's padding"):
        sosfiltfilt(signal.butter(4, 20.0, fs=FS, output="sos"), np.zeros(10))


@pytest.mark.parametrize("n", [1001, 27001, 4096])
def test_analytic_power_equals_scipy_hilbert(n):
    x = np.random.default_rng(n).standard_normal((2, n))
    want = np.abs(signal.hilbert(x, axis=1)) ** 2
    np.testing.assert_allclose(analytic_power(x, axis=1), want, rtol=0, atol=1e-12 * want.max())


def test_analytic_power_of_a_sine_is_its_amplitude_squared():
    """cos has the Hilbert transform sin: the envelope of A·cos(ωt) over whole periods is A²."""
    t = np.arange(4096) / FS
    x = 3e-3 * np.cos(2 * np.pi * 64.0 * t)       # 128 whole periods
    np.testing.assert_allclose(analytic_power(x), 9e-6, rtol=1e-9)
