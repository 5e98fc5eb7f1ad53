"""The PREDICTED alarm rule (railvib.prediction.predicted_alarm), one for both nodes: where in the
interval the DIN 4150-3 guideline is exceeded, against the guideline values of DIN 4150-3 Table 1."""
import math

import pytest

from railvib.evaluation import EvaluationSettings
from railvib.prediction.predicted_alarm import exceeded_at, predicted_alarm
from railvib.prediction.uncertainty import IntervalCoverage, ReceiverInterval


def test_where_the_limit_falls_in_the_interval():
    assert exceeded_at(6e-3, 5e-3, (5.5e-3, 7e-3)) == "low"
    assert exceeded_at(6e-3, 5e-3, (4e-3, 7e-3)) == "centre"
    assert exceeded_at(4e-3, 5e-3, (3e-3, 7e-3)) == "high"
    assert exceeded_at(4e-3, 5e-3, (3e-3, 4.5e-3)) is None
    assert exceeded_at(6e-3, 5e-3) == "centre" and exceeded_at(4e-3, 5e-3) is None
    assert exceeded_at(4e-3, 5e-3, (5.5e-3, 7e-3)) == "low"     # a skewed interval above its centre value
    assert exceeded_at(4e-3, 5e-3, (math.nan, math.nan)) is None


def test_predicted_alarm_uses_din4150_3_table_1():
    """Line 3 (sensitive buildings), foundation, below 10 Hz: 3 mm/s (DIN 4150-3:2016 Table 1)."""
    s = EvaluationSettings(line=3, location="foundation")
    assert predicted_alarm("geo/z", 2.5e-3, 8.0, s, "t2006 at 30 km/h") is None
    hi = predicted_alarm("geo/z", 2.5e-3, 8.0, s, "t2006 at 30 km/h", (1.8e-3, 3.4e-3))
    assert hi.severity == "warning" and hi.exceeded_at == "high" and hi.limit_m_s == pytest.approx(3e-3)
    assert "only at its high end" in hi.text and "90 %: 1.80–3.40 mm/s" in hi.text
    lo = predicted_alarm("geo/z", 4e-3, 8.0, s, "t2006 at 30 km/h", (3.2e-3, 5e-3))
    assert lo.severity == "alarm" and lo.exceeded_at == "low" and lo.interval_m_s == (3.2e-3, 5e-3)
    plain = predicted_alarm("geo/z", 4e-3, 8.0, s, "t2006 at 30 km/h")
    assert plain.severity == "alarm" and plain.interval_m_s is None and "%:" not in plain.text


def test_interval_coverage_counts_only_measured_receivers():
    cov = IntervalCoverage()
    iv = lambda inside: ReceiverInterval((1e-3, 2e-3), (0.1, 0.2), (70, 75), "unsprung mass", 0.9, inside)  # noqa: E731
    cov.add({"a": iv(True), "b": iv(None)})
    cov.add({"a": iv(False), "b": iv(True)})
    assert cov.coverage("a") == (2, 0.5) and cov.coverage("b") == (1, 1.0)
    n, c = cov.coverage("c")
    assert n == 0 and math.isnan(c)
