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
