"""A defect on one rail: the whole vehicle with roll on the two-rail track (issue 9, item 2).

Yardsticks: symmetry (a defect on both rails gives the half vehicle's forces; a defect on the
right rail mirrors one on the left), the weight of the vehicle, linear superposition of the
symmetric and antisymmetric responses for a defect small enough for the Hertz contact to be
nearly linear, and the two-rail track against the same track assembled in physical coordinates.
"""
import dataclasses
import pathlib

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import yaml

from railvib.config import ConfigError
from railvib.physics import ConvergenceError, Defect, simulate_passage
from railvib.physics import passage
from railvib.physics.defects import load_defects
from railvib.physics.track import build, build_two_rails, load_track, receptance
from railvib.physics.vehicle import G_M_S2

ROOT = pathlib.Path(__file__).resolve().parents[1]
V = 30 / 3.6
KW = dict(lead_in_s=0.1, duration_s=0.3)  # the first bogie's two impacts
PULSE = Defect("pulse", 1e-3, 5e-3)


def dynamic(r):
    return r.force_n - r.static_wheel_load_n[:, None]


@pytest.fixture(scope="module")
def half():
    return simulate_passage("t2006", "ballasted", PULSE, V, **KW)


@pytest.fixture(scope="module")
def left():
    return simulate_passage("t2006", "ballasted", dataclasses.replace(PULSE, rails="left"), V, **KW)


def test_defect_on_both_rails_gives_the_half_vehicle_forces_on_each_rail(half):
    """The whole vehicle on two rails with the same defect on both: left and right wheels
    carry exactly the half vehicle's force (symmetry), and the total dynamic force is the
    same whichever model gives it."""
    two = simulate_passage("t2006", "ballasted", PULSE, V, two_rails=True, **KW)
    assert two.rails == ["left", "right"] * 6 and half.rails == ["both"] * 6
    assert two.wheelset_names == [n for n in half.wheelset_names for _ in (0, 1)]
    assert (two.contacts_per_row, half.contacts_per_row) == (1, 2)
    tol = 1e-6 * half.peak_force_n.max()
    for side in (0, 1):
        np.testing.assert_allclose(two.force_n[side::2], half.force_n, rtol=0, atol=tol)
        np.testing.assert_allclose(two.static_wheel_load_n[side::2], half.static_wheel_load_n, rtol=1e-9)
    np.testing.assert_allclose(two.impact_time_s[0::2], half.impact_time_s)
    np.testing.assert_allclose(two.total_dynamic_force_n(), half.total_dynamic_force_n(), rtol=0, atol=2 * tol)


def yaml_mass_kg(name):
    data = yaml.safe_load((ROOT / "config" / "vehicles" / f"{name}.yaml").read_text())
    m = sum(b["mass_kg"] for b in data["bodies"]) + sum(w["mass_kg"] for w in data["wheelsets"])
    return m + sum(w["resilient"]["tyre_mass_kg"] for w in data["wheelsets"] if "resilient" in w)


@pytest.mark.parametrize("name", ["t2006", "am96"])
def test_static_contact_forces_of_the_two_rail_model_sum_to_the_vehicle_weight(name):
    r = simulate_passage(name, "ballasted", Defect("step_up", 1e-3, rails="right"), 10.0, duration_s=0.002)
    assert r.static_wheel_load_n.sum() == pytest.approx(yaml_mass_kg(name) * G_M_S2, rel=1e-9)
    assert r.contacts_per_row == 1 and len(r.rails) == r.force_n.shape[0] == 2 * len(set(r.wheelset_names))
    # the vehicle is symmetric: each wheel carries what its partner on the other rail does
    np.testing.assert_allclose(r.static_wheel_load_n[0::2], r.static_wheel_load_n[1::2], rtol=1e-9)


@pytest.mark.parametrize("kind", ["pulse", "step_up"])
def test_one_rail_response_is_half_the_symmetric_plus_half_the_antisymmetric_for_a_tiny_defect(kind):
    """Linear superposition: input (h, 0) = ½ (h, h) + ½ (h, −h). The models are linear but
    for the Hertz contact; about the static compression δ0 (load F0) a dynamic force ΔF has a
    quadratic part of relative size ε = ΔF / (6 F0) (F = K δ^1.5: F0 (1 + x)^1.5, x = d/δ0,
    quadratic term (3/8) x² against the linear 1.5 x, with ΔF ≈ 1.5 F0 x), which does not
    superpose. A 1 µm defect keeps ΔF below 1 kN on 30 kN, so ε ~ 0.5 %; the residual must stay
    below 2 ε · max |ΔF|, and shrink with ΔF when the defect does."""
    residual_over_eps = []
    for h in (1e-6, 0.25e-6):
        one = simulate_passage("t2006", "ballasted", Defect(kind, h, 5e-3, rails="left"), V, **KW)
        both = simulate_passage("t2006", "ballasted", Defect(kind, h, 5e-3), V, two_rails=True, **KW)
        s = passage.prepare("t2006", "ballasted", Defect(kind, h, 5e-3), V, two_rails=True, **KW)
        s.def_scale[1::2] = -1.0  # +h under the left wheels, −h under the right ones
        anti = passage.result_of(s)
        residual = np.abs(dynamic(one) - 0.5 * (dynamic(both) + dynamic(anti))).max()
        peak_dyn = np.abs(dynamic(one)).max()
        eps = peak_dyn / (6 * one.static_wheel_load_n.min())
        assert 0 < eps < 0.01
        assert residual < 2 * eps * peak_dyn
        residual_over_eps.append(residual / (eps * peak_dyn))
    # it is the contact's quadratic term: the residual scales with ΔF² (same ratio at both sizes)
    assert residual_over_eps[1] == pytest.approx(residual_over_eps[0], rel=0.5)


def test_one_rail_defect_loads_its_own_wheel_more_and_the_other_wheel_a_little(left):
    """The wheel on the defect rail has the larger peak; its partner on the other rail feels the
    impact through the sleepers, the foundation and the bogie (defect-caused force: the run
    minus the same run on a perfect track), smaller but well above the numerical noise."""
    plain = simulate_passage("t2006", "ballasted", Defect("none"), V, two_rails=True, **KW)
    caused = left.force_n - plain.force_n
    for w in (0, 1):  # the first bogie's two wheelsets
        lw, rw = 2 * w, 2 * w + 1
        assert left.rails[lw] == "left" and left.rails[rw] == "right"
        assert left.peak_force_n[lw] > left.peak_force_n[rw] > left.static_wheel_load_n[rw]
        assert np.abs(caused[lw]).max() > 5 * np.abs(caused[rw]).max()
        assert np.abs(caused[rw]).max() > 0.02 * np.abs(caused[lw]).max()
        assert np.abs(caused[rw]).max() > 500.0  # N, far above the 1e-13 m contact tolerance's 1e-4 N
    # the total dynamic force counts every wheel once
    np.testing.assert_allclose(left.total_dynamic_force_n(), dynamic(left).sum(axis=0))


def test_defect_on_the_right_rail_mirrors_one_on_the_left(left):
    right = simulate_passage("t2006", "ballasted", dataclasses.replace(PULSE, rails="right"), V, **KW)
    tol = 1e-6 * left.peak_force_n.max()
    np.testing.assert_allclose(right.force_n[0::2], left.force_n[1::2], rtol=0, atol=tol)
    np.testing.assert_allclose(right.force_n[1::2], left.force_n[0::2], rtol=0, atol=tol)


def physical_two_rail_track(trk, n_bays):
    """The two-rail track in physical coordinates, assembled here from two single-rail tracks
    (rail L DOFs, then rail R DOFs): each pair of half sleepers becomes one rigid sleeper of mass
    2 m_s and roll inertia I_s with the rail seats at ±a, mass matrix in rail-seat coordinates
    (m/4)[[1, 1], [1, 1]] + (I_s / 4a²)[[1, −1], [−1, 1]]; the foundation masses under the left
    and right seats are coupled by the lateral shear spring-damper."""
    one = build(trk, n_bays)
    n = one.n_dof
    M, C, K = (sp.block_diag((x, x)).tolil() for x in (one.M, one.C, one.K))
    a, ms, I = trk.rail_seat_half_spacing_m, trk.sleeper_mass_kg, trk.sleeper_roll_inertia
    m = 2 * ms
    for sl in one.sleeper:
        i, j = sl, sl + n
        M[i, i] += m / 4 + I / (4 * a * a) - ms
        M[j, j] += m / 4 + I / (4 * a * a) - ms
        M[i, j] += m / 4 - I / (4 * a * a)
        M[j, i] += m / 4 - I / (4 * a * a)
    fo = trk.foundation
    kl = fo.coupling_stiffness_n_m if fo.lateral_coupling_stiffness_n_m is None else fo.lateral_coupling_stiffness_n_m
    cl = fo.coupling_damping_n_s_m if fo.lateral_coupling_damping_n_s_m is None else fo.lateral_coupling_damping_n_s_m
    for f in one.foundation:
        i, j = f, f + n
        for A, v in ((K, kl), (C, cl)):
            A[i, i] += v
            A[j, j] += v
            A[i, j] -= v
            A[j, i] -= v
    return one, M.tocsc(), C.tocsc(), K.tocsc()


@pytest.mark.parametrize("changes", [{}, {"sleeper_roll_inertia_kg_m2": 60.0, "rail_seat_half_spacing_m": 0.75}])
def test_two_rail_track_equals_the_track_assembled_in_physical_coordinates(changes):
    """The symmetric/antisymmetric blocks against the physical assembly: point and cross
    receptance of the rails at a sleeper and at mid-span (no absorbing ends, so that the two
    descriptions are the same equations)."""
    trk = dataclasses.replace(load_track("ballasted"), absorbing_length_m=0.0, **changes)
    n_bays = 24
    model = build_two_rails(trk, n_bays)
    one, M, C, K = physical_two_rail_track(trk, n_bays)
    for x in (12 * trk.sleeper_spacing_m, 12.5 * trk.sleeper_spacing_m):
        dofs, N, flex = one.shape_vector(x)
        f = np.zeros(M.shape[0], complex)
        f[dofs] = N  # a unit force on the left rail
        freqs = [5.0, 45.0, 190.0, 370.0, 1000.0]
        point = receptance(model, freqs, x, "left")
        cross = receptance(model, freqs, x, "left", "right")
        for fr, p, c in zip(freqs, point, cross):
            w = 2 * np.pi * fr
            u = spla.spsolve((K + 1j * w * C - w * w * M).tocsc(), f)
            assert p == pytest.approx(N @ u[dofs] + flex, rel=1e-8)
            assert c == pytest.approx(N @ u[dofs + one.n_dof], rel=1e-8)
        assert abs(cross[0]) > 0.01 * abs(point[0])  # the rails are coupled through sleepers and foundation


def test_defect_rails_are_validated():
    with pytest.raises(ValueError, match="rails"):
        Defect("pulse", 1e-3, 5e-3, rails="middle")
    with pytest.raises(ValueError, match="two-rail model"):
        simulate_passage("t2006", "ballasted", dataclasses.replace(PULSE, rails="left"), V, two_rails=False, **KW)


def test_defects_file_rails_field(tmp_path):
    p = tmp_path / "line.yaml"
    p.write_text("defects:\n  - {id: a, type: pulse, height_mm: 1.0, rails: left}\n"
                 "  - {id: b, type: step_up, height_mm: 2.0}\n")
    table = load_defects(p)
    assert table["a"][0].rails == "left" and table["b"][0].rails == "both"
    p.write_text("defects:\n  - {id: a, type: pulse, height_mm: 1.0}\n  - {id: b, type: pulse, height_mm: 1.0, "
                 "rails: centre}\n")
    with pytest.raises(ConfigError) as exc:
        load_defects(p)
    assert exc.value.field == "defects[1].rails" and str(p) in str(exc.value)
    assert "both, left or right" in str(exc.value)


def test_non_convergence_on_two_rails_names_the_wheel():
    s = passage.prepare("t2006", "ballasted", dataclasses.replace(PULSE, rails="left"), V, lead_in_s=0.01,
                        duration_s=0.05)
    with pytest.raises(ConvergenceError, match=r"on wheelset 'ws1' \((left|right) wheel\)"):
        passage.run_prepared(s, max_sweeps=1)
