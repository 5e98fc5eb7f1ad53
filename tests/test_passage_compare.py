"""Measured vs predicted per passage (railvib.monitoring.passage_compare): the dB error and its
running statistics against hand-computed values."""
import math

import numpy as np
import pytest

from railvib.monitoring.passage_compare import ErrorStats, ReceiverComparison, compare, db_ratio, metrics_of


def test_db_ratio():
    assert db_ratio(2e-3, 1e-3) == pytest.approx(20 * math.log10(2))
    assert db_ratio(1e-3, 1e-3) == 0.0
    assert math.isnan(db_ratio(0.0, 1e-3)) and math.isnan(db_ratio(1e-3, math.nan))


def test_errors_of_a_comparison():
    c = ReceiverComparison("f/z", {"ppv": 1e-3, "kb_fmax": 0.2, "vdb": 80.0}, {"ppv": 2e-3, "kb_fmax": 0.1, "vdb": 84.5})
    e = c.error_db
    assert e["ppv"] == pytest.approx(6.0206, abs=1e-4)
    assert e["kb_fmax"] == pytest.approx(-6.0206, abs=1e-4)
    assert e["vdb"] == pytest.approx(4.5)
    assert c.as_dict()["error_db"]["ppv"] == pytest.approx(e["ppv"])


def test_running_statistics_equal_the_batch_ones():
    rng = np.random.default_rng(4)
    errs = rng.normal(1.5, 2.0, 40)
    st = ErrorStats()
    for e in errs:
        st.add([ReceiverComparison("a/z", {"ppv": 1e-3}, {"ppv": 1e-3 * 10 ** (e / 20)})])
    s = st.get("a/z", "ppv")
    assert s["n"] == 40
    assert s["mean_db"] == pytest.approx(errs.mean(), abs=1e-9)
    assert s["std_db"] == pytest.approx(errs.std(ddof=1), abs=1e-9)
    assert s["min_db"] == pytest.approx(errs.min()) and s["max_db"] == pytest.approx(errs.max())
    assert math.isnan(st.get("other/z")["mean_db"])


def test_metrics_of_a_sine():
    """A 20 Hz sine of 1 mm/s: PPV 1 mm/s; the two sides of a comparison from the same signal agree."""
    fs = 1024.0
    t = np.arange(int(4 * fs)) / fs
    v = 1e-3 * np.sin(2 * np.pi * 20 * t)
    m = metrics_of(v, fs, ["a/z"])
    assert m["a/z"]["ppv"] == pytest.approx(1e-3, rel=1e-3)
    assert m["a/z"]["dominant_frequency_hz"] == pytest.approx(20, abs=0.5)
    (c,) = compare(m, m)
    assert c.error_db["ppv"] == 0.0


def test_published_histories_give_the_prediction_of_the_passage_itself():
    """The comparator's path: a passage's forces as the simulator publishes them (resampled, each
    history starting in the static equilibrium), rebuilt by force_record_of_histories, predict what
    the pipeline predicts from the simulation itself (the static load taken from the first sample
    equals the equilibrium load the simulation reports)."""
    from railvib.config import CONFIG_DIR
    from railvib.monitoring.passage_compare import force_record_of_histories, predicted_of_forces
    from railvib.physics import Defect, simulate_passage
    from railvib.prediction.predict import force_record
    from railvib.prediction.site import load_site
    mob = load_site(CONFIG_DIR / "sites" / "seed001_like.yaml").mobility
    res = simulate_passage("t2006", "ballasted", Defect("step_up", 1e-3), 30 / 3.6)
    pub = force_record(res, 2048.0)
    rec = force_record_of_histories(pub.force_n.astype(np.float32), 2048.0, 0.0, "both", pub.names, pub.rails)
    np.testing.assert_allclose(rec.static_n, res.static_wheel_load_n, rtol=1e-3)  # + the sleeper-passing ripple
    a = predicted_of_forces(rec, mob, mob.receivers)
    b = predicted_of_forces(res, mob, mob.receivers)
    for r in mob.receivers:
        assert a[r]["ppv"] == pytest.approx(b[r]["ppv"], rel=1e-4)
        assert a[r]["vdb"] == pytest.approx(b[r]["vdb"], abs=1e-3)


def _passages(v, fs, settings):
    from railvib.monitoring.comparator import ChunkIn, Comparator
    c = Comparator(settings, emit_metrics=False)
    n = int(round(0.05 * fs))
    chunks = [ChunkIn("geo", 500.0 + i / fs, fs, ["z"], v[None, i:i + n], k)
              for k, i in enumerate(range(0, v.size, n))]
    return c.process_many(chunks)[2]


def test_din45672_2_of_a_detected_passage_by_hand():
    """A 6 s, 40 Hz sine burst of 2 mm/s amplitude at 4096 Hz (its middle 0.5 % higher), detected as a
    passage: T1 = 4 s around the middle,
    ṽ_T1 = A/√2 (40 Hz is flat in the 4–315 Hz range); the 40 Hz third octave over T1 holds the whole
    tone: L = 20 lg((A/√2)/5e-8 m/s); the event value carries the energy A²/2 · 6 s to one hour:
    v_E = (A/√2)·sqrt(6 s/3600 s)."""
    from railvib.monitoring.comparator import ComparatorSettings
    fs, a = 4096.0, 2e-3
    t = np.arange(int(20 * fs)) / fs
    bump = 1 + 0.005 * np.exp(-((t - 10) / 0.3) ** 2)   # puts the maximum of v_F at 10 s (T1 = 8-12 s)
    v = a * bump * np.sin(2 * np.pi * 40.0 * t) * ((t >= 7) & (t < 13))
    (p,) = _passages(v, fs, ComparatorSettings(vehicles=()))
    d = p.din45672_2["geo/z"]
    rms = a / math.sqrt(2)
    assert d["evaluated"] and d["working_range"] == "railway" and d["reference"] == "re 5e-8 m/s"
    assert d["t1_s"] == pytest.approx(4.0, abs=1 / fs) and d["rms_t1_m_s"] == pytest.approx(rms, rel=0.005)
    assert d["third_octave_interval_db"]["40"] == pytest.approx(20 * math.log10(rms / 5e-8), abs=0.1)
    assert d["third_octave_interval_db"]["40"] - d["third_octave_interval_db"]["80"] > 20
    assert d["v_e_m_s"] == pytest.approx(rms * math.sqrt(6.0 / 3600.0), rel=0.01)
    assert d["l_ve_db"] == pytest.approx(20 * math.log10(d["v_e_m_s"] / 5e-8), abs=1e-9)
    assert p.speed_dict()["din45672_2"]["geo/z"] == d


def test_din45672_2_needs_630_hz_for_the_railway_range_and_the_building_range_is_selectable():
    from railvib.monitoring.comparator import ComparatorSettings
    fs = 512.0
    t = np.arange(int(20 * fs)) / fs
    v = 2e-3 * np.sin(2 * np.pi * 20.0 * t) * ((t >= 7) & (t < 13))
    (p,) = _passages(v, fs, ComparatorSettings(vehicles=()))
    d = p.din45672_2["geo/z"]
    assert not d["evaluated"] and "at least 630 Hz" in d["note"] and "512 Hz" in d["note"]
    (p,) = _passages(v, fs, ComparatorSettings(vehicles=(), working_range="building"))
    d = p.din45672_2["geo/z"]
    assert d["evaluated"] and d["working_range"] == "building"
    assert d["rms_t1_m_s"] == pytest.approx(2e-3 / math.sqrt(2), rel=0.01)
    with pytest.raises(ValueError, match="working_range 'road'"):
        ComparatorSettings(working_range="road")


def test_energy_average_per_vehicle_class():
    """Two passages of class a (v_E 1 and 3 µm/s) and one of b: the class a average is
    sqrt((1² + 3²)/2) µm/s, L_vE its level; unevaluated passages do not count."""
    from railvib.analyze import passage_class_averages
    ps = [{"vehicle": "a", "din45672_2": {"s/z": {"evaluated": True, "v_e_m_s": 1e-6, "rms_t1_m_s": 1e-4,
                                                   "rms_t2_m_s": 1e-4}}},
          {"vehicle": "a", "din45672_2": {"s/z": {"evaluated": True, "v_e_m_s": 3e-6, "rms_t1_m_s": 3e-4,
                                                   "rms_t2_m_s": 2e-4}}},
          {"vehicle": "", "din45672_2": {"s/z": {"evaluated": True, "v_e_m_s": 2e-6, "rms_t1_m_s": 1e-4,
                                                  "rms_t2_m_s": 1e-4}}},
          {"vehicle": "a", "din45672_2": {"s/z": {"evaluated": False, "note": "..."}}}]
    out = passage_class_averages(ps)
    a = out["a"]["s/z"]
    assert a["passages"] == 2 and a["v_e_m_s"] == pytest.approx(math.sqrt(5) * 1e-6)
    assert a["l_ve_db"] == pytest.approx(20 * math.log10(math.sqrt(5) * 1e-6 / 5e-8))
    assert a["rms_t1_m_s"] == pytest.approx(math.sqrt(5) * 1e-4)
    assert out["unidentified"]["s/z"]["passages"] == 1
