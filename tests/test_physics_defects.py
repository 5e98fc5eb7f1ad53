"""Defects seen through the wheel: seed 000 eq. (4)–(5), seed 002 eq. (7), physics.md."""
import numpy as np
import pytest

from railvib.physics import Defect
from railvib.physics.contact import hertz_constant_zhai, linearised_stiffness
from railvib.physics.defects import aar_irregularity, aar_psd_m2_per_rad_m, wheel_envelope

R = 0.34
H = 1e-3


def test_step_up_is_seed_002_eq_7():
    l0 = np.sqrt(H * (2 * R - H))  # contact with the edge starts l0 before it
    x = np.linspace(-0.05, 0.05, 2001)
    expected = np.where(x < -l0, 0.0, np.where(x < 0, np.sqrt(np.maximum(R**2 - x**2, 0)) + H - R, H))
    np.testing.assert_allclose(wheel_envelope(x, Defect("step_up", H), R), expected, atol=1e-12)
    assert l0 == pytest.approx(0.026, abs=5e-4)  # physics.md: 26 mm


def test_pulse_climbs_and_falls_symmetrically_seed_000():
    l, d = 5e-3, Defect("pulse", H, 5e-3)
    x = np.linspace(-0.04, 0.045, 1701)
    y = wheel_envelope(x, d, R)
    np.testing.assert_allclose(y, wheel_envelope(l - x, d, R), atol=1e-12)
    assert y.max() == pytest.approx(H)
    assert wheel_envelope(0.03 + l, d, R) == 0.0


def test_negative_pulse_sinks_l2_over_8r_physics_md():
    l = 5e-3
    sink = -wheel_envelope(l / 2, Defect("negative_pulse", H, l), R)
    assert sink == pytest.approx(R - np.sqrt(R**2 - (l / 2) ** 2), rel=1e-9)
    assert sink == pytest.approx(l**2 / (8 * R), rel=1e-3)
    assert sink == pytest.approx(1e-5, rel=0.1)  # seed 001: "the apparent height is only 0.01 mm"


def test_ramp_is_followed_between_its_corners():
    """On a slope m the centre is R·sqrt(1 + m²) above the surface vertically below it."""
    l = 0.05
    m = H / l
    x = np.linspace(0.002, l - R * m - 1e-3, 50)  # tangent point on the ramp, clear of the top corner
    np.testing.assert_allclose(wheel_envelope(x, Defect("ramp", H, l), R), H * x / l + R * (np.sqrt(1 + m * m) - 1),
                               atol=1e-10)


def test_unknown_defect_and_bad_sizes():
    with pytest.raises(ValueError, match="unknown defect type"):
        Defect("crater")
    with pytest.raises(ValueError, match="height"):
        Defect("pulse", -1e-3, 5e-3)
    with pytest.raises(ValueError, match="length"):
        Defect("pulse", 1e-3, 0.0)


def test_hertz_constant_and_linear_stiffness_physics_md():
    kh = hertz_constant_zhai(0.34)
    assert kh == pytest.approx(1.1e11, rel=0.05)
    # "about 1.2–1.5 GN/m for P0 of 40–60 kN"
    assert linearised_stiffness(40e3, kh) == pytest.approx(1.2e9, rel=0.05)
    assert linearised_stiffness(60e3, kh) == pytest.approx(1.4e9, rel=0.05)


def test_aar_irregularity_is_seeded_and_has_the_class_variance():
    x = np.arange(0.0, 2000.0, 0.2)
    a = aar_irregularity(x, 4, np.random.default_rng(1))
    b = aar_irregularity(x, 4, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    om = np.linspace(2 * np.pi / 50, 2 * np.pi / 1.0, 400)
    var = np.trapezoid(aar_psd_m2_per_rad_m(om, 4), om)
    assert np.var(a) == pytest.approx(var, rel=0.25)
    assert np.std(aar_irregularity(x, 6, np.random.default_rng(2))) < np.std(a)  # class 6 is the best track
    with pytest.raises(ValueError):
        aar_psd_m2_per_rad_m(om, 7)
