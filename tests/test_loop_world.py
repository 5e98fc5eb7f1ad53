"""The loop on the simulated world (railvib/world), whose ground, loads and noise are NOT the
predictor's model: passages found and timed by the comparator's core, speed and vehicle from the
axle impacts, the mobility from virtual drop-weight tests, the defect height inverted from the
measured PPVs (railvib invert). The truth (1 mm step-up on both rails, config/worlds/
tram_line_seed.yaml) is told to nobody but this test.

Issue 10, done when: "the defect height within 15 % of the truth from ≥ 5 passages, with the
interval containing the truth".
"""
import json

import pytest

from railvib.world import World, load_world, resolve_world_path, run_drop_test

TRUE_HEIGHT_MM = 1.0
SECONDS = 330.0  # 8 passages with the world's 30–60 s headways


@pytest.fixture(scope="module")
def world_files(tmp_path_factory):
    """A calibrated record of the world (as its `run --csv`) and a drop test on each rail."""
    from railvib.cli.predict import mobility_main
    d = tmp_path_factory.mktemp("world")
    cfg = load_world(resolve_world_path("tram_line_seed"))
    w = World(cfg, seed=1)
    rec = d / "rec.csv"
    truth = w.write_record_csv(rec, SECONDS)
    mobs = {}
    for rail in ("near", "far"):
        dw = World(cfg, seed=1)
        res = run_drop_test(dw, d / f"drop_{rail}.csv", rail=rail)
        assert mobility_main([str(res.path), "--force-column", "force", "--force-full-scale",
                              f"{res.force_full_scale_n:g}", "--out", str(d / f"drop_{rail}.npz")]) == 0
        mobs[rail] = d / f"drop_{rail}.npz"
    return rec, mobs, truth


def _invert(rec, mobility, capsys):
    from railvib.cli.invert import main
    assert main([str(rec), "--mobility", mobility, "--vehicle", "t2006", "--defect-type", "step_up", "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_speeds_of_the_world_passages_are_measured_within_3_percent(world_files):
    from railvib.analyze import comparator_settings, record_passages
    from railvib.evaluation import EvaluationSettings
    from railvib.io.tabular import read_csv
    rec, _, truth = world_files
    found = record_passages(read_csv(rec), comparator_settings(EvaluationSettings(), vehicles=["t2006", "am96"]))
    t0 = load_world(resolve_world_path("tram_line_seed")).start_epoch_s
    assert len(found) == len(truth) >= 5
    for p, tr in zip(found, truth):
        assert p["vehicle"] == "t2006" and p["speed_method"] == "axle_spacing"
        assert p["start_s"] - 3.0 < tr["t_impact_s"] - t0 < p["end_s"]
        assert p["speed_kmh"] == pytest.approx(tr["speed_kmh"], rel=0.03)


def test_the_defect_height_is_inverted_within_15_percent_with_the_truth_in_its_interval(world_files, capsys):
    """A drop test on each rail (each rail's force through its own mobility)."""
    rec, mobs, _ = world_files
    out = _invert(rec, f"{mobs['near']},{mobs['far']}", capsys)
    d = out["defect"]
    assert out["passages"] >= 5
    assert d["height_mm"] == pytest.approx(TRUE_HEIGHT_MM, rel=0.15)
    assert d["height_mm_low"] <= TRUE_HEIGHT_MM <= d["height_mm_high"]


def test_a_drop_test_on_one_rail_taken_for_both_is_biased(world_files, capsys):
    """The same passages with only the near rail's mobility (the seeds' practice: one point
    mobility at the defect, the same for both rails): in this world the far rail's waves partly
    cancel the near rail's, so the one-rail mobility over-predicts by ~6 dB and the inverted
    height comes out about half the truth, with an interval that does NOT contain it — the
    reason railvib takes a drop test on each rail (RailMobilities)."""
    rec, mobs, _ = world_files
    d = _invert(rec, str(mobs["near"]), capsys)["defect"]
    assert d["height_mm"] < 0.7 * TRUE_HEIGHT_MM
    assert d["height_mm_high"] < TRUE_HEIGHT_MM


def test_measured_vs_predicted_per_passage_is_reported(world_files):
    """railvib.prediction.loop.compare_record: every world passage predicted at its measured speed
    and compared per receiver; the dB errors are reported (not asserted small: that is the
    finding), consistent with the measured and predicted values, and gathered per receiver."""
    import math
    from railvib.io.tabular import read_csv
    from railvib.physics import Defect
    from railvib.prediction.loop import compare_record
    from railvib.prediction.mobility import load_mobility
    from railvib.prediction.predict import RailMobilities
    rec, mobs, truth = world_files
    mob = RailMobilities(load_mobility(mobs["near"]), load_mobility(mobs["far"]))
    out = compare_record(read_csv(rec), mob, Defect("step_up", 1e-3), vehicles=["t2006"])
    compared = [p for p in out["passages"] if "receivers" in p]
    assert len(compared) == len(truth)
    for p in compared:
        assert p["speed_method"] == "axle_spacing"
        for r in p["receivers"]:
            m, pr, e = r["measured"]["ppv"], r["predicted"]["ppv"], r["error_db"]["ppv"]
            assert e == pytest.approx(20 * math.log10(pr / m), abs=1e-9)
    st = out["error_stats"]["foundation/z"]["ppv"]
    assert st["n"] == len(truth) and math.isfinite(st["mean_db"]) and math.isfinite(st["std_db"])
