"""Passages: perfect track, step convergence, seed 001 (T2006 at 30 km/h) and seed 000
(AM96 at 125 km/h over the rectangular joint), bad input and non-convergence."""
import numpy as np
import pytest

from railvib.physics import ConvergenceError, Defect, default_time_step, load_vehicle, simulate_passage
from railvib.physics import passage

V_TRAM = 30 / 3.6  # seed 001
SEED_001_IMPACT_S = [0.98, 1.19, 1.89, 2.09, 2.79, 2.99]
PULSE = Defect("pulse", 1e-3, 5e-3)


@pytest.fixture(scope="module")
def t2006_pulse():
    return simulate_passage("t2006", "ballasted", PULSE, V_TRAM)  # lead-in 0.98 s, as seed 001 fig. 5


def dominant_hz(x, fs, lo, hi):
    x = (x - x.mean()) * np.hanning(len(x))
    nf = 1 << 18
    spec = np.abs(np.fft.rfft(x, nf))
    f = np.fft.rfftfreq(nf, 1 / fs)
    band = (f > lo) & (f < hi)
    return f[band][np.argmax(spec[band])]


def test_perfect_track_force_is_static_load_with_sleeper_passing_ripple():
    r = simulate_passage("t2006", "ballasted", Defect("none"), V_TRAM, duration_s=1.5)
    d = 0.70  # ballasted.yaml sleeper spacing
    for j in (0, 2):
        f = r.force_n[j, r.time_s > 0.3]
        static = r.static_wheel_load_n[j]
        assert f.mean() == pytest.approx(static, rel=2e-3)
        assert np.abs(f - static).max() < 0.01 * static  # "a small ripple"
        assert dominant_hz(f, r.sample_rate_hz, 2, 100) == pytest.approx(V_TRAM / d, abs=0.5)


def test_halving_the_time_step_changes_the_peak_impact_force_by_less_than_1_percent():
    kw = dict(lead_in_s=0.1, duration_s=0.16)  # the leading wheelset's impact
    dt = default_time_step(load_vehicle("t2006"), PULSE, V_TRAM)
    a = simulate_passage("t2006", "ballasted", PULSE, V_TRAM, dt, **kw)
    b = simulate_passage("t2006", "ballasted", PULSE, V_TRAM, dt / 2, **kw)
    assert a.dt_s == dt and b.dt_s == dt / 2
    assert a.peak_force_n[0] == pytest.approx(b.peak_force_n[0], rel=0.01)
    assert a.peak_force_n[0] > 2 * a.static_wheel_load_n[0]  # it is an impact


def test_coarse_steps_away_from_the_defect_do_not_change_the_forces():
    """The default run takes larger steps while no wheelset is at the defect; compared with
    the fine step throughout: same peaks, same history."""
    kw = dict(duration_s=1.45)  # the first bogie's two impacts and their decay
    two_rate = simulate_passage("t2006", "ballasted", PULSE, V_TRAM, **kw)
    fine = simulate_passage("t2006", "ballasted", PULSE, V_TRAM, coarse_factor=1, **kw)
    np.testing.assert_allclose(two_rate.peak_force_n, fine.peak_force_n, rtol=1e-3)
    assert np.abs(two_rate.force_n - fine.force_n).max() < 0.01 * fine.peak_force_n.max()


def test_t2006_impact_times_are_those_of_seed_001(t2006_pulse):
    """NOT a validation: the T2006 axle layout was fitted to these impact times (ERRATA item 2).
    It checks that the fit is what config/vehicles/t2006.yaml holds and that the peak force of
    each wheelset falls at the moment its centre reaches the defect (geometry of the run)."""
    r = t2006_pulse
    t_peak = r.time_s[np.argmax(r.force_n, axis=1)]
    np.testing.assert_allclose(t_peak, SEED_001_IMPACT_S, atol=0.02)
    np.testing.assert_allclose(r.impact_time_s, SEED_001_IMPACT_S, atol=0.02)
    assert r.wheelset_names == ["ws1", "ws2", "ws3", "ws4", "ws5", "ws6"]
    assert r.force_n.shape == (6, len(r.time_s)) and r.time_s[-1] == pytest.approx(3.49, abs=0.01)
    assert np.all(r.force_n >= 0)  # no tension: loss of contact is F = 0


def test_t2006_oscillates_at_14_to_18_hz_after_each_impact(t2006_pulse):
    """Seed 001: "strong oscillations after each impact ... approximately 16 Hz ... the
    bogie bounce mode"; the vehicle-mode band 5–30 Hz, below the wheel-on-track resonance.
    NOT a validation: the primary suspension was chosen to give ~16 Hz (ERRATA item 3; the
    oscillation is the bogie pitch mode, 16.4 Hz, bounce being 14.8 Hz) — this checks the fit."""
    r = t2006_pulse
    for j, t_hit in enumerate(r.impact_time_s):
        m = (r.time_s > t_hit + 0.04) & (r.time_s < t_hit + 0.20)
        assert 14.0 <= dominant_hz(r.force_n[j, m], r.sample_rate_hz, 5, 30) <= 18.0
        dyn = r.force_n[j, m] - r.static_wheel_load_n[j]
        assert np.abs(dyn).max() > 0.05 * r.static_wheel_load_n[j]  # "strong"


def test_pulse_beats_ramp_and_negative_pulse_is_much_milder_seed_001():
    kw = dict(lead_in_s=0.1, duration_s=0.3)
    dyn = {}
    for d in (PULSE, Defect("ramp", 1e-3, 0.05), Defect("negative_pulse", 1e-3, 5e-3)):
        r = simulate_passage("t2006", "ballasted", d, V_TRAM, **kw)
        dyn[d.kind] = r.peak_force_n[0] - r.static_wheel_load_n[0]
    assert dyn["pulse"] > 1.5 * dyn["ramp"] > 0
    assert dyn["negative_pulse"] < 0.1 * dyn["pulse"]


def test_am96_at_125_kmh_shows_the_bogie_wheelbase_modulation_seed_000():
    """Equal impacts of the two axles of a bogie, a = 2.56 m apart, multiply the spectrum by
    |cos(π f a / V)|: lines at k V / a (≈ 13.6 Hz, 27.1 Hz, ...), zeros half-way between."""
    v = 125 / 3.6
    r = simulate_passage("am96", "ballasted", Defect("rectangular_joint", 1e-3, 6e-3), v, lead_in_s=0.1,
                         run_out_s=0.3, output_every=4)
    dyn = (r.force_n - r.static_wheel_load_n[:, None]).sum(axis=0)
    nf = 1 << 20
    spec = np.abs(np.fft.rfft(dyn, nf))
    f = np.fft.rfftfreq(nf, 1 / r.sample_rate_hz)
    f_line = v / 2.56
    assert f_line == pytest.approx(13.6, abs=0.05)
    for k in range(1, 5):
        line = spec[np.abs(f - k * f_line) < 0.7].max()
        gap = spec[np.abs(f - (k - 0.5) * f_line) < 0.7].max()
        assert line > 2 * gap, k


@pytest.mark.parametrize("speed, match", [(-1.0, "speed"), (0.0, "speed"), (1000 / 3.6, "speed"),
                                          (float("nan"), "speed")])
def test_bad_speed(speed, match):
    with pytest.raises(ValueError, match=match):
        simulate_passage("t2006", "ballasted", PULSE, speed)


def test_defect_longer_than_the_track():
    with pytest.raises(ValueError, match="longer than the modelled track"):
        simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 100.0), V_TRAM)


def test_unknown_vehicle_or_track_names_the_file():
    from railvib.config import ConfigError
    with pytest.raises(ConfigError, match="tram9000.yaml"):
        simulate_passage("tram9000", "ballasted", PULSE, V_TRAM)
    with pytest.raises(ConfigError, match="gravel.yaml"):
        simulate_passage("t2006", "gravel", PULSE, V_TRAM)


def test_a_step_that_does_not_converge_names_time_and_wheel():
    s = passage.prepare("t2006", "ballasted", PULSE, V_TRAM, lead_in_s=0.01, duration_s=0.05)
    with pytest.raises(ConvergenceError, match=r"at t = 0\.00\d{4} s on wheelset 'ws1'"):
        passage.run_prepared(s, max_sweeps=1)


def test_random_irregularity_is_reproducible_with_the_given_generator():
    kw = dict(duration_s=0.3, irregularity_class=5)
    a = simulate_passage("t2006", "ballasted", Defect("none"), V_TRAM, rng=np.random.default_rng(7), **kw)
    b = simulate_passage("t2006", "ballasted", Defect("none"), V_TRAM, rng=np.random.default_rng(7), **kw)
    np.testing.assert_array_equal(a.force_n, b.force_n)
    assert a.force_n.std() > 0
    with pytest.raises(ValueError, match="Generator"):
        simulate_passage("t2006", "ballasted", Defect("none"), V_TRAM, **kw)
