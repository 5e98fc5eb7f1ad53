"""DIN 4150-3 guideline values, PPV and dominant frequency, FTA VdB — against closed forms."""
import math

import numpy as np
import pytest

from railvib.signal.meter import analyze_record, spectrum_dominant_frequency
from railvib.standards import din4150_3, fta

# Table 1 of DIN 4150-3, typed again from standards.md: (1 Hz, 10 Hz, 50 Hz, 100 Hz), top floor
RETYPED = {1: ((20, 20, 40, 50), 40), 2: ((5, 5, 15, 20), 15), 3: ((3, 3, 8, 10), 8)}


@pytest.mark.parametrize("line", [1, 2, 3])
def test_foundation_corners_and_mid_bands(line):
    (v1, v10, v50, v100), top = RETYPED[line]
    g = lambda f: din4150_3.guideline_mm_s(f, line, "foundation")  # noqa: E731
    assert [g(1), g(5), g(10), g(50), g(100), g(250), g(0.5)] == [v1, v1, v10, v50, v100, v100, v1]
    assert g(30) == pytest.approx(v10 + (v50 - v10) * 20 / 40)
    assert g(75) == pytest.approx(v50 + (v100 - v50) * 25 / 50)
    assert din4150_3.guideline_mm_s(30, line, "top_floor") == top
    assert din4150_3.guideline_mm_s(30, line, "floor_slab") == 20
    assert din4150_3.guideline_mm_s(30, line, "top_floor", "long_term") == {1: 10, 2: 5, 3: 2.5}[line]


def test_long_term_foundation_is_not_defined_and_line_4_is_refused():
    with pytest.raises(ValueError, match="long-term"):
        din4150_3.guideline_mm_s(10, 2, "foundation", "long_term")
    with pytest.raises(ValueError, match="line"):
        din4150_3.guideline_mm_s(10, 4)


def test_verdict_and_utilisation():
    v = din4150_3.assess(6.0, 30.0, 2, "foundation")   # limit 10 mm/s at 30 Hz
    assert (v.limit_mm_s, v.utilisation, v.verdict) == (10.0, 0.6, "below")
    assert din4150_3.assess(5.5, 5.0, 2).verdict == "exceeded"


@pytest.mark.parametrize("f_hz", [4.0, 12.5, 37.0, 80.0])
def test_ppv_and_zero_crossing_frequency_of_a_burst(f_hz):
    fs = 2048.0
    t = np.arange(int(4 * fs)) / fs
    env = np.exp(-((t - 2.0) / 0.4) ** 2)
    v = 2.5e-3 * env * np.sin(2 * np.pi * f_hz * (t - 2.0) + 0.7)
    r = analyze_record(v, fs)["ch0"]
    assert r.ppv_m_s == pytest.approx(np.max(np.abs(v)), rel=1e-12)
    assert r.dominant_frequency_hz == pytest.approx(f_hz, rel=0.02)
    assert spectrum_dominant_frequency(v, fs) == pytest.approx(f_hz, abs=0.3)


def test_vdb_of_a_known_sine():
    """1 mm/s amplitude: v_rms = 0.7071 mm/s → 20 log10(7.071e-4 / 2.54e-8) = 88.89 VdB."""
    fs = 1024.0
    t = np.arange(int(5 * fs)) / fs
    r = analyze_record(1e-3 * np.sin(2 * np.pi * 10 * t), fs)["ch0"]
    assert r.vdb_max == pytest.approx(20 * math.log10(1e-3 / math.sqrt(2) / 2.54e-8), abs=0.01)
    assert fta.vdb(2.54e-8) == pytest.approx(0.0)


def test_vdb_undefined_for_records_shorter_than_its_window():
    r = analyze_record(np.full(300, 1e-3), 512.0)["ch0"]
    assert math.isnan(r.vdb_max)


def test_nan_sample_is_an_error_naming_channel_and_sample():
    v = np.zeros((2, 1000))
    v[1, 417] = np.nan
    with pytest.raises(ValueError, match=r"channel 'y': sample 417"):
        analyze_record(v, 1000.0, ["x", "y"])


def test_peak_vector_sum_of_three_axes_streaming_equals_batch():
    """Three orthogonal components of one sine with phase shifts: PVS = max sqrt(Σ v_i²), independent of chunks."""
    from railvib.signal.meter import VibrationMeter
    fs = 1024.0
    t = np.arange(int(4 * fs)) / fs
    v = np.vstack([3e-3 * np.sin(2 * np.pi * 10 * t), 4e-3 * np.sin(2 * np.pi * 10 * t), 1e-3 * np.cos(2 * np.pi * 7 * t)])
    oracle = float(np.max(np.sqrt(np.sum(v ** 2, axis=0))))
    res = analyze_record(v, fs, ["x", "y", "z"], vector_groups=[("x", "y", "z")])
    assert res["_pvs"]["x+y+z"] == pytest.approx(oracle, rel=1e-12)
    m = VibrationMeter(fs, ["x", "y", "z"], vector_groups=[("x", "y", "z")])
    for i in range(0, v.shape[1], 37):
        m.feed(v[:, i:i + 37])
    assert m.pvs_m_s["x+y+z"] == pytest.approx(oracle, rel=1e-12)
    assert oracle > max(res[a].ppv_m_s for a in "xyz")
