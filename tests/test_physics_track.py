"""Track model against closed forms (physics.md: beam on a two-layer elastic foundation),
and the moving track section against a fixed long track."""
import dataclasses
import pathlib

import numpy as np
import pytest
import scipy.linalg
import yaml

from railvib.config import ConfigError
from railvib.physics import Defect, simulate_passage, solver
from railvib.physics.passage import lower_band
from railvib.physics.track import Track, build, half_bandwidth, load_track, receptance

TRACKS = pathlib.Path(__file__).resolve().parents[1] / "config" / "tracks"

# physics.md's worked example (checked there: peaks near 80 Hz and 350 Hz, 9.05 µm/kN)
EXAMPLE = Track(name="physics.md example", rail_bending_stiffness_n_m2=6.4e6, rail_mass_kg_m=60.0,
                sleeper_spacing_m=0.6, pad_stiffness_n_m=150e6, pad_damping_n_s_m=30e3, sleeper_mass_kg=150.0,
                ballast_stiffness_n_m=60e6, ballast_damping_n_s_m=60e3, foundation=None)


def closed_form_receptance(f_hz, ei, mr, d, kp, cp, ms, kb, cb, foundation=None):
    """α(ω) = 1 / (8 EI β³), β⁴ = (k_f(ω) − m_r ω²) / (4 EI), typed from physics.md (not from
    the code); an optional lumped foundation (m_f, k_f, c_f) in series below the ballast."""
    w = 2 * np.pi * np.asarray(f_hz, dtype=float)
    kpt = kp + 1j * w * cp
    kbt = kb + 1j * w * cb
    if foundation is not None:
        mf, kf, cf = foundation
        zf = kf + 1j * w * cf - mf * w**2
        kbt = kbt * zf / (kbt + zf)
    kfw = kpt * (kbt - ms * w**2) / (kpt + kbt - ms * w**2) / d
    beta = ((kfw - mr * w**2) / (4 * ei)) ** 0.25
    return 1 / (8 * ei * beta**3)


def peaks(f, a):
    """Frequencies of the local maxima of |a|."""
    m = np.abs(a)
    i = np.nonzero((m[1:-1] > m[:-2]) & (m[1:-1] > m[2:]))[0] + 1
    return f[i]


def fe_receptance(track, f):
    model = build(track, 100)  # 60-70 m with absorbing ends
    mid = 50 * track.sleeper_spacing_m
    # mean of the point receptance above a sleeper and at mid-span (the continuous
    # support of the closed form smears the sleepers)
    return 0.5 * (receptance(model, f, mid) + receptance(model, f, mid + track.sleeper_spacing_m / 2))


@pytest.mark.parametrize("n_e", [1, 2, 3, 4])
def test_static_receptance_is_winkler_deflection_of_physics_md(n_e):
    a = fe_receptance(dataclasses.replace(EXAMPLE, elements_per_bay=n_e), [0.5])[0]
    assert abs(a) * 1e9 == pytest.approx(9.05, rel=0.02)  # µm/kN, physics.md


@pytest.mark.parametrize("n_e", [2, 4])
def test_receptance_peaks_match_two_layer_closed_form(n_e):
    f = np.arange(20.0, 700.0, 2.0)
    fe = fe_receptance(dataclasses.replace(EXAMPLE, elements_per_bay=n_e), f)
    cf = closed_form_receptance(f, 6.4e6, 60.0, 0.6, 150e6, 30e3, 150.0, 60e6, 60e3)
    p_cf = peaks(f, cf)
    p_fe = peaks(f, fe)
    assert len(p_cf) == 2 and 60 < p_cf[0] < 100 and 300 < p_cf[1] < 400  # physics.md: ~80 and ~350 Hz
    assert len(p_fe) == 2
    np.testing.assert_allclose(p_fe, p_cf, rtol=0.05)
    # below the pinned-pinned resonance the two agree closely in magnitude too
    np.testing.assert_allclose(np.abs(fe), np.abs(cf), rtol=0.12)


@pytest.mark.parametrize("name", ["ballasted", "slab"])
def test_shipped_tracks_have_their_resonances_where_the_parameters_put_them(name):
    """The shipped tracks against the closed form with their foundation mass as one more
    layer in series. The closed form has no neighbour coupling of the foundation masses,
    so the comparison switches it off; below 0.8 f_pp (pinned-pinned, physics.md)."""
    trk = load_track(name)
    fo = trk.foundation
    uncoupled = dataclasses.replace(trk, foundation=dataclasses.replace(fo, coupling_stiffness_n_m=0.0,
                                                                        coupling_damping_n_s_m=0.0))
    ei, mr, d = trk.rail_bending_stiffness_n_m2, trk.rail_mass_kg_m, trk.sleeper_spacing_m
    f_pp = (np.pi / d) ** 2 * np.sqrt(ei / mr) / (2 * np.pi)
    f = np.arange(10.0, 0.8 * f_pp, 2.0)
    cf = closed_form_receptance(f, ei, mr, d, trk.pad_stiffness_n_m, trk.pad_damping_n_s_m, trk.sleeper_mass_kg,
                                trk.ballast_stiffness_n_m, trk.ballast_damping_n_s_m,
                                (fo.mass_kg, fo.stiffness_n_m, fo.damping_n_s_m))
    fe = fe_receptance(uncoupled, f)
    p_cf, p_fe = peaks(f, cf), peaks(f, fe)
    assert len(p_cf) >= 2 and len(p_fe) == len(p_cf)
    np.testing.assert_allclose(p_fe, p_cf, rtol=0.05)
    assert abs(fe[0]) == pytest.approx(abs(cf[0]), rel=0.03)
    # the coupling spreads the load over more foundation masses: a stiffer track
    assert abs(fe_receptance(trk, f[:1])[0]) < abs(fe[0])


def test_moving_track_section_matches_a_fixed_long_track():
    """The section that moves with the vehicle (margins 8 m, absorbing ends) gives the same
    forces as one fixed section covering the whole run."""
    d = Defect("pulse", 1e-3, 5e-3)
    kw = dict(lead_in_s=0.1, duration_s=0.25, coarse_factor=1)
    moving = simulate_passage("t2006", "ballasted", d, 30 / 3.6, **kw)
    fixed = simulate_passage("t2006", "ballasted", d, 30 / 3.6, moving_track=False, margin_m=20.0, **kw)
    np.testing.assert_allclose(moving.peak_force_n, fixed.peak_force_n, rtol=1e-3)
    assert np.abs(moving.force_n - fixed.force_n).max() < 0.015 * fixed.peak_force_n.max()


@pytest.mark.parametrize("n_e", [1, 2, 3, 4])
@pytest.mark.parametrize("with_foundation", [True, False])
def test_kernel_band_solve_is_exact_for_every_supported_mesh(n_e, with_foundation):
    """The kernel's band Cholesky solve (padded to HB_MAX) against LAPACK's (scipy
    solveh_banded) on the effective matrix of the 40 µs step; the assembled half-bandwidth
    is the one half_bandwidth() states, within HB_MAX."""
    trk = load_track("ballasted")
    trk = dataclasses.replace(trk, elements_per_bay=n_e, foundation=trk.foundation if with_foundation else None)
    tm = build(trk, 30)
    dt = 4e-5
    ab = lower_band(tm.K + (2 / dt) * tm.C + (4 / dt**2) * tm.M)
    assert ab.shape[0] - 1 == half_bandwidth(n_e, with_foundation) <= solver.HB_MAX
    b = np.random.default_rng(n_e).standard_normal(tm.n_dof)
    xp = np.zeros(tm.n_dof + 2 * solver.HB_MAX)
    solver.band_solve_padded(*solver.band_factor_rows(ab), b, xp)
    ref = scipy.linalg.solveh_banded(ab, b, lower=True)
    np.testing.assert_allclose(xp[solver.HB_MAX:-solver.HB_MAX], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert not xp[:solver.HB_MAX].any() and not xp[-solver.HB_MAX:].any()


def _track_file(tmp_path, **changes):
    data = yaml.safe_load((TRACKS / "ballasted.yaml").read_text())
    data.update(changes)
    p = tmp_path / "mesh.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("value", [5, 0, "two", 2.5])
def test_elements_per_bay_outside_the_kernel_names_file_and_field(tmp_path, value):
    p = _track_file(tmp_path, elements_per_bay=value)
    with pytest.raises(ConfigError) as exc:
        load_track(p)
    assert exc.value.path == str(p) and exc.value.field == "elements_per_bay"
    assert str(p) in str(exc.value) and "elements_per_bay" in str(exc.value)


@pytest.mark.parametrize("n_e", [1, 3, 4])
def test_elements_per_bay_1_to_4_load(tmp_path, n_e):
    assert load_track(_track_file(tmp_path, elements_per_bay=n_e)).elements_per_bay == n_e


def test_a_mesh_wider_than_the_kernel_band_names_file_and_field(tmp_path, monkeypatch):
    """A mesh the kernel cannot solve (half-bandwidth 2·3 + 2 = 8 with a foundation, against a
    kernel built for 6) is refused when the file is read, not deep inside a run."""
    monkeypatch.setattr(solver, "HB_MAX", 6)
    p = _track_file(tmp_path, elements_per_bay=3)
    with pytest.raises(ConfigError, match=r"mesh\.yaml: field 'elements_per_bay'.*HB_MAX = 6"):
        load_track(p)


def test_track_built_in_code_with_an_unsupported_mesh_is_refused():
    with pytest.raises(ValueError, match="elements_per_bay"):
        build(dataclasses.replace(EXAMPLE, elements_per_bay=5), 10)


def test_two_rail_track_fields_are_read_and_validated(tmp_path):
    from railvib.physics.track import antisymmetric_track
    data = yaml.safe_load((TRACKS / "ballasted.yaml").read_text())
    data["support"].update(sleeper_roll_inertia_kg_m2=100.0, rail_seat_half_spacing_m=0.75)
    data["foundation"].update(lateral_coupling_stiffness_n_m=1.0e7, lateral_coupling_damping_n_s_m=2.0e4)
    p = tmp_path / "two.yaml"
    p.write_text(yaml.safe_dump(data))
    trk = load_track(p)
    a = antisymmetric_track(trk)
    # antisymmetric motion: sleeper roll I / a² shared by two rail seats, lateral coupling stretched twice
    assert a.sleeper_mass_kg == pytest.approx(100.0 / (2 * 0.75**2))
    assert a.foundation.stiffness_n_m == pytest.approx(trk.foundation.stiffness_n_m + 2.0e7)
    assert a.foundation.damping_n_s_m == pytest.approx(trk.foundation.damping_n_s_m + 4.0e4)
    # defaults: a uniform 2.5 m sleeper of mass 2 m_s, seats at ±0.7175 m, lateral = longitudinal coupling
    d = load_track("ballasted")
    assert d.sleeper_roll_inertia == pytest.approx(2 * d.sleeper_mass_kg * 2.5**2 / 12)
    assert d.rail_seat_half_spacing_m == 0.7175
    assert antisymmetric_track(d).foundation.stiffness_n_m == pytest.approx(
        d.foundation.stiffness_n_m + 2 * d.foundation.coupling_stiffness_n_m)
    for section, field in (("support", "sleeper_roll_inertia_kg_m2"), ("foundation", "lateral_coupling_stiffness_n_m"),
                           ("support", "rail_seat_half_spacing_m")):
        bad = yaml.safe_load((TRACKS / "ballasted.yaml").read_text())
        bad[section][field] = -1.0
        q = tmp_path / f"bad_{field}.yaml"
        q.write_text(yaml.safe_dump(bad))
        with pytest.raises(ConfigError, match=rf"{section}\.{field}"):
            load_track(q)
