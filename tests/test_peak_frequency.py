"""The frequency of a peak (DIN 4150-3's frequency-dependent guideline value) from zero crossings
and, before the peak has come, from the rising flank: closed-form sines as the yardstick."""
import math

import numpy as np
import pytest

from railvib.signal.frequency import flank_frequency_hz, peak_half_cycle

FS = 2048.0


def sine_flank(f_hz, phase0, arc, fs=FS, amp=1.0):
    """A sine's samples from phase ``phase0`` (its first sample) to ``arc`` [rad] (< π/2: rising)."""
    n = int((arc - phase0) / (2 * math.pi * f_hz) * fs) + 1
    return amp * np.sin(2 * math.pi * f_hz * np.arange(n) / fs + phase0)


@pytest.mark.parametrize("f_hz", [2.0, 5.0, 8.0, 13.0, 30.0])
@pytest.mark.parametrize("phase0", [0.0, 0.2])
@pytest.mark.parametrize("arc", [0.7, 1.2, 1.5])
def test_flank_of_a_sine_gives_its_frequency(f_hz, phase0, arc):
    x = sine_flank(f_hz, phase0, arc, amp=6e-3)
    f = flank_frequency_hz(x, FS, start_s=-phase0 / (2 * math.pi * f_hz))
    if x.size < 12 and math.isnan(f):
        return                     # a few samples only (30 Hz, 0.7 rad): no estimate, the quarter period decides
    assert f == pytest.approx(f_hz, rel=1e-6)


def test_flank_with_noise_is_within_a_few_percent():
    """0.3 % noise on a 1 rad flank (a geophone's noise under a 6 mm/s peak): unbiased, a few % scatter."""
    rng = np.random.default_rng(4150)
    for f_hz in (4.0, 8.0, 12.0):
        x = sine_flank(f_hz, 0.0, 1.0, amp=6e-3)
        est = np.array([flank_frequency_hz(x + 2e-5 * rng.standard_normal(x.size), FS) for _ in range(100)])
        assert np.all(np.isfinite(est))
        err = est / f_hz - 1
        assert abs(np.mean(err)) < 0.01 and np.sqrt(np.mean(err ** 2)) < 0.03


def test_flank_that_is_no_sine_gives_no_estimate():
    t = np.arange(40) / FS
    assert math.isnan(flank_frequency_hz(3e-3 * t / t[-1], FS))                  # a ramp (a triangle's flank)
    assert math.isnan(flank_frequency_hz(np.expm1(100 * t), FS))                  # growth
    x = sine_flank(8.0, 0.0, 1.2, amp=6e-3)
    ripple = x + 1.5e-3 * np.sin(2 * math.pi * 150.0 * np.arange(x.size) / FS)    # 25 % of another component
    assert math.isnan(flank_frequency_hz(ripple, FS))
    falling = sine_flank(8.0, 0.0, 2.6, amp=6e-3)                                  # past its peak
    assert math.isnan(flank_frequency_hz(falling, FS))
    assert math.isnan(flank_frequency_hz(sine_flank(8.0, 0.0, 0.2), FS))          # too short an arc


def test_local_frequency_at_a_rising_last_sample_is_the_flanks_sine():
    """The record ends on the flank, before the peak: the quarter period from the crossing to the
    last sample would say 1/(4·e) (19.9 Hz here); the flank's sine says 8 Hz."""
    rng = np.random.default_rng(1)
    quiet = 1e-6 * rng.standard_normal(200)
    x = np.concatenate([quiet, sine_flank(8.0, 0.0, 0.8, amp=8e-3)[1:]])
    e = (x.size - 1 - 200 + 1) / FS
    assert 1 / (4 * e) > 15.0
    assert peak_half_cycle(x, x.size - 1, FS)[0] == pytest.approx(8.0, rel=0.01)
    # the peak inside the record: crossings around it, the half period
    y = np.concatenate([quiet, np.sin(2 * math.pi * 8.0 * np.arange(400) / FS) * 8e-3])
    assert peak_half_cycle(y, 200 + 64, FS)[0] == pytest.approx(8.0, rel=0.01)


def test_noise_flips_before_a_burst_from_rest_do_not_lengthen_its_first_half_cycle():
    """A 20 Hz half cycle from rest after 15 samples of noise that happen to be positive: the zero
    crossings say the half cycle began 7 ms early (15.6 Hz); sign flips below 1 % of the peak do not count."""
    quiet = np.r_[-1e-5, np.full(15, 1e-5)]
    half = 7e-3 * np.sin(2 * math.pi * 20.0 * np.arange(1, 103) / FS)       # one cycle, its zero on quiet[-1]
    x = np.concatenate([quiet, half, 1e-5 * np.ones(5)])
    k = quiet.size + int(np.argmax(half))
    assert peak_half_cycle(x, k, FS)[0] == pytest.approx(20.0, rel=0.01)


def test_a_flank_slower_than_the_signals_recent_half_cycles_is_not_taken():
    """After half cycles of 30 Hz, a flank that bends like a 12 Hz sine is no evidence of a 12 Hz half
    cycle (a broadband signal turns when it will): the quarter period from the start decides."""
    t30 = np.arange(int(0.3 * FS)) / FS
    hist = 6e-3 * np.sin(2 * math.pi * 30.0 * t30)
    hist = hist[:np.flatnonzero((hist[:-1] < 0) & (hist[1:] >= 0))[-1] + 1]    # ends just below 0
    flank = sine_flank(12.0, 0.0, 1.0, amp=8e-3)[1:]
    x = np.concatenate([hist, flank])
    assert flank_frequency_hz(flank, FS) == pytest.approx(12.0, rel=1e-3)       # alone it is a 12 Hz sine
    a, b = hist[-1], flank[0]
    start = hist.size - 1 + a / (a - b)
    assert peak_half_cycle(x, x.size - 1, FS)[0] == pytest.approx(FS / (4 * (x.size - 1 - start)), rel=1e-9)
