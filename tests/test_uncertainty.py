"""The interval of a prediction (railvib.prediction.uncertainty), against values derived apart from it.

* the mobility's part: 150 drop tests with different noise, each giving a measured mobility; the
  interval of each (fixed forces, the mobility drawn from its own random error) must hold the PPV
  that the TRUE mobility gives in close to 90 % of the tests (a binomial count, not a fit);
* the propagation end to end: a dipped joint's dynamic force is linear in its depth (Jenkins et al.
  1974; tests/test_physics_yardsticks.py holds P2 − P0 ∝ 2α), so with only the depth drawn the
  PPV interval is the nominal PPV scaled by the drawn depths' order statistics;
* Wilks' order statistics, the inputs each provenance key sets, the forces' cache and the CLI.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys

import numpy as np
import pytest

from railvib.physics import Defect, load_track, load_vehicle, simulate_passage
from railvib.prediction import uncertainty as unc
from railvib.prediction.mobility import estimate_mobility
from railvib.prediction.predict import force_record, predict_passage
from railvib.signal.meter import analyze_record

sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from test_mobility import FS, T_PULSE, drop_record, modal_mobility, sdof_modes  # noqa: E402


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RAILVIB_CACHE_DIR", str(tmp_path / "cache"))


def test_order_bounds_are_wilks():
    """n = 96 at 90 %: r = ⌊97 × 0.05⌋ = 4, the 4th smallest and 4th largest; and a next draw falls
    inside with probability (n + 1 − 2r)/(n + 1) = 0.918 (counted over 20 000 uniform sets)."""
    x = np.arange(96.0)[::-1]
    assert unc.order_bounds(x, 0.9) == (3.0, 92.0)
    assert unc.order_bounds(np.arange(10.0), 0.9) == (0.0, 9.0)   # r at least 1
    rng = np.random.default_rng(3)
    inside = 0
    for _ in range(20000):
        lo, hi = unc.order_bounds(rng.random(96), 0.9)
        inside += lo <= rng.random() <= hi
    assert inside / 20000 == pytest.approx(89 / 97, abs=0.006)


def test_each_provenance_key_is_one_input_setting_all_its_fields():
    veh, trk = load_vehicle("t2006"), load_track("ballasted")
    inputs = unc.model_inputs(veh, trk)
    keys = [i.key for i in inputs]
    assert len(keys) == len(set(keys))
    assumed = {p.key for p in list(veh.provenance.values()) + list(trk.provenance.values()) if p.kind == "assumed"}
    assert assumed | {"hertz_constant"} == set(keys)
    mass = next(i for i in inputs if i.key == "wheelsets[*].mass_kg")
    assert len(mass.fields) == len(veh.wheelsets) and mass.label == "unsprung mass" and mass.scale == "uniform"
    pad = next(i for i in inputs if i.key == "support.pad_stiffness_n_m")
    secondary = next(i for i in inputs if i.key == "suspensions[secondary_*].stiffness_n_m")
    assert secondary.scale == "log"                                    # a factor range
    u = np.full(len(inputs), 0.5)
    u[inputs.index(mass)] = 1.0
    u[inputs.index(pad)] = 0.0
    u[inputs.index(secondary)] = 0.5
    v2, t2, other = unc.apply(veh, trk, inputs, u)
    assert other == {}
    assert all(w.mass_kg == 1100.0 for w in v2.wheelsets)            # the range's top, every wheelset
    assert t2.pad_stiffness_n_m == 6.0e7
    # a factor [0.5, 2] drawn log-uniformly: its middle is the value itself
    for s0, s1 in zip(veh.suspensions, v2.suspensions):
        if s0.name.startswith("secondary"):
            assert s1.stiffness_n_m == pytest.approx(s0.stiffness_n_m, rel=1e-12)
    k_h = next(i for i in inputs if i.key == "hertz_constant")
    assert v2.hertz_constant_n_m1p5 == pytest.approx(math.sqrt(k_h.fields[0][1] * k_h.fields[0][2]))
    # the loaded objects are untouched
    assert load_vehicle("t2006").wheelsets[0].mass_kg == veh.wheelsets[0].mass_kg != 1100.0


def test_mobility_interval_holds_the_true_mobility_in_90_percent_of_drop_tests():
    """150 drop tests (8 hits, white velocity noise: γ² down to the 0.9 threshold in the band) on an
    SDOF whose mobility is known; forces of a T2006 passage. The interval of each test's mobility
    (forces fixed, 48 draws) holds the PPV through the true mobility in 0.87 of the tests (measured; with
    96 draws 0.88, and 0.883 over 300 tests), within the binomial spread of 0.90 (3 s.d. = 0.07). Without the mobility's error the
    interval is one value and holds it in none; with ε halved, in about 0.6."""
    rec = force_record(simulate_passage("t2006", "ballasted", Defect("step_up", 1e-3, 5e-3), 30 / 3.6), FS)
    modes = sdof_modes(400.0, 30.0, 0.08)
    times = 0.5 + 1.2 * np.arange(8)
    pulses = [(t, 20e3, T_PULSE) for t in times]
    ens = unc.fixed_force_ensemble(rec, 48)    # Wilks at 48: the 2nd smallest and largest, 45/49 ≥ 0.9
    hits, widths, tests = 0, [], 150
    for seed in range(tests):
        rng = np.random.default_rng(5000 + seed)
        force, vel = drop_record(times[-1] + 1.2, pulses, modes, rng, 0.0, 1.5e-2)
        mob = estimate_mobility(force, vel[None, :], FS, ["geo"], window_s=1.0, exp_tau_s=math.inf,
                                force_window=False)
        true = dataclasses.replace(mob, values=modal_mobility(mob.frequency_hz, modes)[None, :])  # same band
        ppv_true = analyze_record(predict_passage(rec, true)[1], FS, ["geo"])["geo"].ppv_mm_s
        lo, hi = unc.propagate(ens, mob, 0.9, seed=seed).bounds("geo", "ppv_mm_s")
        hits += lo <= ppv_true <= hi
        widths.append(hi / lo)
    coverage = hits / tests
    assert 0.83 <= coverage <= 0.97, coverage
    assert 1.01 < np.median(widths) < 1.2        # not trivially wide (measured 1.05)


def test_depth_interval_of_a_dipped_joint_is_the_nominal_scaled_by_the_drawn_depths():
    """Only the depth drawn (1–3 mm, a 4 m dipped joint at 30 km/h, the mobility and the model exact):
    the PPV is linear in the depth (P2 − P0 ∝ 2α), so its bounds are PPV(2 mm) × h_(r) / 2 mm with
    h_(r) the order statistics of the drawn depths (measured within 0.6 %)."""
    from railvib.prediction.site import load_site
    from railvib.prediction.study import site_paths
    mob = load_site(site_paths("seed001_like")[0]).prediction_mobility
    pi = unc.PassageInputs("t2006", "ballasted", Defect("dipped_joint", 2e-3, 4.0), 30 / 3.6,
                           height_range_m=(1e-3, 3e-3), model=False)
    ens = unc.force_ensemble(pi, 12, seed=4, workers=1)
    assert [i.key for i in ens.inputs] == ["height"]
    iv = unc.propagate(ens, mob, 0.9, mobility_uncertain=False)
    depths = 1e-3 + 2e-3 * ens.u[:, 0]
    h_lo, h_hi = unc.order_bounds(depths, 0.9)
    v_nom = predict_passage(ens.nominal, mob)[1]
    nominal = analyze_record(v_nom, ens.fs_hz, list(mob.receivers))
    for r in mob.receivers:
        lo, hi = iv.bounds(r, "ppv_mm_s")
        assert lo == pytest.approx(nominal[r].ppv_mm_s * h_lo / 2e-3, rel=0.015)
        assert hi == pytest.approx(nominal[r].ppv_mm_s * h_hi / 2e-3, rel=0.015)
        assert iv.largest_source(r) == "defect height"
        assert iv.sensitivity[r]["defect height"] > 0.99      # monotone: rank correlation 1


def test_forces_are_cached_per_passage_and_a_broken_cache_file_is_recomputed():
    pi = unc.PassageInputs("t2006", "ballasted", Defect("step_up", 1e-3, 5e-3), 30 / 3.6,
                           height_range_m=(0.5e-3, 1.5e-3), model=False)
    ens = unc.force_ensemble(pi, 10, seed=4, workers=1)
    again = unc.force_ensemble(pi, 10, seed=4, workers=1)
    assert not ens.from_cache and again.from_cache
    assert np.array_equal(again.u, ens.u) and np.array_equal(again.total, ens.total)
    other = unc.force_ensemble(dataclasses.replace(pi, speed_m_s=31 / 3.6), 10, seed=4, workers=1)
    assert not other.from_cache                                       # another speed: other forces
    # both rails' mobilities equal: the same velocities as one mobility taken for both rails
    from railvib.prediction.predict import RailMobilities
    from railvib.prediction.site import load_site
    from railvib.prediction.study import site_paths
    mob = load_site(site_paths("seed001_like")[0]).prediction_mobility
    one = unc.propagate(ens, mob, mobility_uncertain=False)
    two = unc.propagate(ens, RailMobilities(mob, mob), mobility_uncertain=False)
    for r in mob.receivers:
        np.testing.assert_allclose(two.samples[r]["ppv_mm_s"], one.samples[r]["ppv_mm_s"], rtol=1e-9)
    for p in unc.cache_dir().glob("*.npz"):
        p.write_bytes(b"not an npz")
    third = unc.force_ensemble(pi, 10, seed=4, workers=1)
    assert not third.from_cache and np.array_equal(third.total, ens.total)


def test_predict_cli_prints_and_returns_the_interval(capsys):
    from railvib.cli.predict import predict_main
    argv = ["--vehicle", "t2006", "--defect", "step_up", "--speed-kmh", "30", "--site", "seed001_like",
            "--samples", "16", "--speed-sd-kmh", "2", "--height-range-mm", "0.8,1.2"]
    assert predict_main(argv + ["--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    kinds = {i["kind"] for i in rep["interval_inputs"]}
    assert {"vehicle", "track", "contact", "speed", "defect", "mobility"} <= kinds
    for name, r in rep["receivers"].items():
        iv = r["interval"]
        assert iv["confidence"] == 0.9 and iv["samples"] == 16
        for key in ("ppv_mm_s", "kb_fmax", "vdb_max", "din4150_3_utilisation"):
            lo, hi = iv[key]
            assert 0 < lo < hi, (name, key)
        assert iv["din4150_3_utilisation"][1] < 1 and iv["largest_source"] in iv["sources"]
    assert rep["interval_from_cache"] is False
    assert predict_main(argv) == 0                                  # the same draws: from the cache
    out = capsys.readouterr().out
    first = out.splitlines()[0]
    # 16 draws hold a next one with probability 15/17 (Wilks): the label says 88 %, not the 90 % asked for
    assert "mm/s (88 %: " in first and (", mostly " in first or "no single input" in first), first
    assert all(r["interval"]["achieved_confidence"] == pytest.approx(15 / 17, abs=1e-4) for r in rep["receivers"].values())


@pytest.mark.parametrize("extra, message", [
    (["--height-range-mm", "2,1"], "0 < LOW <= HIGH"),
    (["--height-range-mm", "a,b"], "LOW,HIGH"),
    (["--forces", "x.csv"], "either --forces"),
    (["--samples", "5"], "--samples"),
    (["--confidence", "1"], "--confidence"),
])
def test_predict_cli_refuses_bad_interval_options(extra, message, capsys):
    from railvib.cli.predict import predict_main
    argv = ["--vehicle", "t2006", "--defect", "step_up", "--speed-kmh", "30", "--site", "seed001_like"] + extra
    assert predict_main(argv) == 2
    assert message in capsys.readouterr().err
