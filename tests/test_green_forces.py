"""The world's own force model (railvib.world.green_forces: a moving Green's function contact on the
analytic track), against values derived apart from it:

* its analytic track's receptance against railvib.physics' finite-element track (another
  formulation: discrete supports, Hermite beam elements, a lattice foundation);
* its time-domain contact, on a profile small enough to be linear, against linear receptance coupling
  in the frequency domain, F = r / (α_w + α_r + 1/k_c) (Thompson 2009 ch. 5);
* its impact forces against railvib.physics' for the same vehicle, track and defect (two solutions of
  the same physics written apart: the FE track and Newmark kernel with the wheels coupled through the
  rail, against a Green's function, a wheel chain and no coupling);
* the world running on it.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from railvib.physics import Defect, load_track, load_vehicle, simulate_passage
from railvib.physics.contact import hertz_constant_zhai
from railvib.physics.track import build, receptance
from railvib.world import green_forces as G


def test_analytic_track_receptance_is_the_finite_element_tracks():
    """5–500 Hz, the ballasted and the slab track, at a sleeper bay's middle: within 0.4 dB and 3°
    (measured: 0.31 dB, 2.6°); without the foundation's shear coupling it is 1 dB off at 5 Hz."""
    f = np.array([5, 10, 20, 40, 60, 100, 150, 200, 300, 399, 401, 500.0])
    for name in ("ballasted", "slab"):
        trk = load_track(name)
        tm = build(trk, 60)
        fe = receptance(tm, f, 30.5 * trk.sleeper_spacing_m)
        an = G.track_receptance(trk, f)
        db = 20 * np.log10(np.abs(an) / np.abs(fe))
        deg = np.degrees(np.angle(an / fe))
        assert np.max(np.abs(db)) < 0.4, (name, db)
        assert np.max(np.abs(deg)) < 3.0, (name, deg)
    trk = load_track("ballasted")
    plain = G._closed_form(trk, 2 * np.pi * f[:1])
    assert abs(20 * np.log10(abs(plain[0]) / abs(receptance(build(trk, 60), f[:1], 30.5 * 0.7)[0]))) > 0.8
    # its Green's function integrates to the static compliance (the truncation loses 2e-5 of it)
    assert G.track_green(trk).sum() == pytest.approx(G.track_receptance(trk, [1e-3])[0].real, rel=1e-4)


def test_time_domain_contact_on_a_small_profile_is_linear_receptance_coupling():
    """A 20 µm cosine dip 0.25 m long (33 Hz at 30 km/h: near the wheel's P2 mode) under a T2006 wheel: the Green's function contact (time
    domain, non-linear Hertz, Newmark wheel chain) against F = r/(α_w + α_r + 1/k_c) (frequency domain):
    the force histories within 2 % of the linear peak (measured 0.9 %; peak 347 N)."""
    veh, trk = load_vehicle("t2006"), load_track("ballasted")
    chain = G.wheel_chains(veh)[0]
    k_h = hertz_constant_zhai(veh.wheel_radius_m)
    v = 30 / 3.6
    n = int(round(1.6 / v / G.DT_S))
    x = -0.3 + v * G.DT_S * np.arange(n)
    r = np.where((x > 0) & (x < 0.25), -10e-6 * (1 - np.cos(2 * np.pi * x / 0.25)), 0.0)
    nonlinear = G.impact_forces(chain, trk, r, k_h)
    linear = G.rough_forces(chain, trk, r, 1 / G.DT_S, k_h)
    peak = np.max(np.abs(linear))
    assert peak > 200.0                                            # a force to compare [N]
    assert np.max(np.abs(nonlinear - linear)) < 0.02 * peak, np.max(np.abs(nonlinear - linear)) / peak


@pytest.mark.parametrize("kind, height_mm, length_m, kmh", [("step_up", 1.0, 5e-3, 30.0), ("step_up", 1.0, 5e-3, 60.0),
                                                          ("dipped_joint", 2.0, 4.0, 30.0)])
def test_impact_forces_agree_with_railvib_physics(kind, height_mm, length_m, kmh):
    """The leading wheelset over the defect: P1 (or P2 for the dip) within 8 % (measured −4.4 %,
    −6.5 %, −2.5 %: the Green's function has no discrete supports and no wheels coupled through the
    rail); the force low-passed at 200 Hz (what the ground carries) within 4 % at its peak and r.m.s.
    over 0.3 s (measured within 2.6 %)."""
    veh, trk = load_vehicle("t2006"), load_track("ballasted")
    d = Defect(kind, height_mm * 1e-3, length_m)
    g = G.green_passage(veh, trk, d, kmh / 3.6, lead_in_s=0.98, run_out_s=0.5)
    p = simulate_passage(veh, trk, d, kmh / 3.6)
    assert g.peak_force_n[0] == pytest.approx(p.peak_force_n[0], rel=0.08)
    assert g.static_wheel_load_n[0] == pytest.approx(veh.total_mass_kg * 9.80665 / 12)

    def low(res):
        t0 = res.impact_time_s[0]
        keep = (res.time_s >= t0 - 0.02) & (res.time_s <= t0 + 0.3)
        sos = signal.butter(4, 200, fs=res.sample_rate_hz, output="sos")
        return signal.sosfiltfilt(sos, res.force_n[0] - res.static_wheel_load_n[0])[keep]
    a, b = low(g), low(p)
    assert np.max(np.abs(a)) == pytest.approx(np.max(np.abs(b)), rel=0.04)
    assert np.sqrt(np.mean(a ** 2)) == pytest.approx(np.sqrt(np.mean(b ** 2)), rel=0.04)


def test_world_runs_on_the_green_forces(tmp_path):
    from railvib.world import World, load_world, resolve_world_path
    cfg = load_world(resolve_world_path("tram_line_seed"))
    rec = {}
    for model in ("physics", "green"):
        w = World(dataclasses.replace(cfg, force_model=model), seed=3)
        truth = w.write_record_csv(tmp_path / f"{model}.csv", 20.0)
        rec[model] = truth
        assert w.truth[0]["force_model"] == model
    assert len(rec["physics"]) == len(rec["green"]) >= 1
    for a, b in zip(rec["physics"], rec["green"]):
        assert a["speed_kmh"] == b["speed_kmh"]                   # the same timetable
        for ch, ppv in a["ppv_true_mm_s"].items():
            assert b["ppv_true_mm_s"][ch] == pytest.approx(ppv, rel=0.25), ch   # close, not equal
        assert a["peak_force_n"] != b["peak_force_n"]
