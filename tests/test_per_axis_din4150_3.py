"""DIN 4150-3 per axis: which axes each location judges, against which value, with the duration
configured; the sensors file says which axis is vertical."""
import json

import numpy as np
import pytest

from railvib.config import ConfigError
from railvib.evaluation import EvaluationSettings
from railvib.monitoring.comparator import (NOT_JUDGED_FLOOR_SLAB, NOT_JUDGED_TOP_FLOOR, ChunkIn, Comparator,
                                           ComparatorSettings, SensorOptions, din4150_3_axes)
from railvib.monitoring.episodes import ALARM

FS = 1024.0


def burst_on(axis_i, n_axes=3, amp=20e-3, f=8.0, dur=20.0):
    """A 2 s sine burst of ``amp`` [m/s] at f [Hz] on one axis, the others silent."""
    t = np.arange(int(dur * FS)) / FS
    v = np.zeros((n_axes, t.size))
    v[axis_i] = amp * np.sin(2 * np.pi * f * t) * ((t > 8) & (t < 10))
    return v


def alarms_of(v, axes=("x", "y", "z"), location="", settings=None, options=None):
    s = settings or ComparatorSettings()
    if options:
        s.sensor_options = options
    c = Comparator(s)
    n = 51
    out = []
    for k, i in enumerate(range(0, v.shape[1], n)):
        out += c.process(ChunkIn("s", 1000.0 + i / FS, FS, list(axes), v[:, i:i + n], k, location=location))[0]
    return c, [a for a in out if a.standard == "DIN 4150-3"]


def alarmed_axes(alarms):
    return {a.axis for a in alarms if a.severity == ALARM}


def test_which_axes_each_location_judges():
    assert din4150_3_axes("foundation", ["x", "y", "z"]) == {"x": "", "y": "", "z": ""}
    assert din4150_3_axes("top_floor", ["x", "y", "z"]) == {"x": "", "y": "", "z": NOT_JUDGED_TOP_FLOOR}
    assert din4150_3_axes("floor_slab", ["x", "y", "z"]) == {"x": NOT_JUDGED_FLOOR_SLAB, "y": NOT_JUDGED_FLOOR_SLAB,
                                                             "z": ""}
    # a single geophone says its own orientation: "n" (north) horizontal on the top floor, "v" vertical
    assert din4150_3_axes("top_floor", ["n"], vertical_axis="") == {"n": ""}
    assert din4150_3_axes("floor_slab", ["v"], vertical_axis="v") == {"v": ""}
    assert din4150_3_axes("floor_slab", ["e"], vertical_axis="")["e"].startswith(NOT_JUDGED_FLOOR_SLAB)


@pytest.mark.parametrize("axis_i, expect", [(0, {"x"}), (1, {"y"}), (2, {"z"})])
def test_foundation_judges_every_axis_by_the_foundation_curve(axis_i, expect):
    """8 mm/s at 8 Hz: above the 5 mm/s of line 2 at the foundation, on any axis."""
    _, al = alarms_of(burst_on(axis_i, amp=8e-3), location="foundation")
    assert alarmed_axes(al) == expect
    assert all(a.limit == pytest.approx(5e-3) for a in al if a.severity == ALARM)


def test_top_floor_judges_the_horizontal_axes_only():
    """20 mm/s at 8 Hz is above the 15 mm/s top-floor value (line 2): on x an ALARM, on z nothing."""
    _, al = alarms_of(burst_on(0), location="top_floor")
    assert alarmed_axes(al) == {"x"} and all(a.limit == pytest.approx(15e-3) for a in al if a.severity == ALARM)
    _, al = alarms_of(burst_on(2), location="top_floor")
    assert al == []


def test_floor_slab_judges_the_vertical_axis_against_20_mm_s():
    _, al = alarms_of(burst_on(2, amp=25e-3), location="floor_slab")
    assert alarmed_axes(al) == {"z"} and all(a.limit == pytest.approx(20e-3) for a in al if a.severity == ALARM)
    _, al = alarms_of(burst_on(0, amp=25e-3), location="floor_slab")
    assert al == []


def test_the_sensors_file_vertical_axis_and_location_override_the_chunk():
    """Axes named 1, 2, 3 with "3" vertical on a floor slab: only axis 3 is judged."""
    opts = {"s": SensorOptions("floor_slab", "3")}
    _, al = alarms_of(burst_on(2, amp=25e-3), axes=("1", "2", "3"), options=opts)
    assert alarmed_axes(al) == {"3"}
    _, al = alarms_of(burst_on(0, amp=25e-3), axes=("1", "2", "3"), options=opts)
    assert al == []


def test_long_term_duration_is_respected_on_the_top_floor():
    """Long-term, line 2, top floor: 5 mm/s (Table 3); 8 mm/s on x alarms, which short-term (15) does not."""
    s = ComparatorSettings(evaluation=EvaluationSettings(location="top_floor", duration="long_term"))
    _, al = alarms_of(burst_on(0, amp=8e-3), settings=s)
    assert alarmed_axes(al) == {"x"} and all(a.limit == pytest.approx(5e-3) for a in al if a.severity == ALARM)
    assert "long-term" in next(a for a in al if a.severity == ALARM).clause
    _, al = alarms_of(burst_on(0, amp=8e-3), location="top_floor")
    assert al == [] or ALARM not in {a.severity for a in al}


def test_long_term_at_the_foundation_says_there_is_no_such_value():
    s = ComparatorSettings(evaluation=EvaluationSettings(location="top_floor", duration="long_term"))
    c, al = alarms_of(burst_on(0, amp=8e-3), location="foundation", settings=s)
    assert any("no long-term guideline value" in n and "short-term" in n for n in c.stats["s"].notes)
    assert alarmed_axes(al) == {"x"}


def _sensors_file(tmp_path, body):
    p = tmp_path / "s.yaml"
    p.write_text("device: d\nbackend: {type: udp, port: 9}\nsensors:\n  - id: g\n    kind: geophone\n" + body)
    return p


def test_sensors_file_needs_a_vertical_axis_where_it_matters(tmp_path):
    from railvib.acquisition.config import load_device_config
    axes = ("    axes: [{axis: n, channel: A, calibration: {input: geophone}},\n"
            "           {axis: e, channel: B, calibration: {input: geophone}}]\n")
    p = _sensors_file(tmp_path, "    location: floor_slab\n" + axes)
    with pytest.raises(ConfigError) as e:
        load_device_config(p)
    assert str(p) in str(e.value) and "sensors[0].vertical_axis" in str(e.value)
    p = _sensors_file(tmp_path, "    location: floor_slab\n    vertical_axis: up\n" + axes)
    with pytest.raises(ConfigError, match=r"sensors\[0\].vertical_axis.*one of this sensor's axes \(n, e\)"):
        load_device_config(p)
    p = _sensors_file(tmp_path, "    location: top_floor\n    vertical_axis: none\n" + axes)
    assert load_device_config(p).sensors[0].vertical_axis == ""
    p = _sensors_file(tmp_path, "    location: foundation\n" + axes)   # not needed at the foundation
    assert load_device_config(p).sensors[0].vertical_axis is None


def test_shipped_phone_on_the_platform_is_judged_on_its_vertical_axis(capsys):
    """config/sensors/hsr_station_phone.yaml: floor slab, z vertical: z against 20 mm/s, x and y not judged."""
    from tests.conftest import ROOT
    from railvib.cli.analyze import main
    f = ROOT / "config" / "sensors" / "hsr_station_phone.yaml"
    if not f.is_file() or not (f.parent / "../../../shared/data/hsr-station-vibration").resolve().is_dir():
        pytest.skip("shared data not beside the checkout")
    assert main([str(f), "--json", "--allow-low-rate"]) == 0
    rep = json.loads(capsys.readouterr().out)
    ch = rep["channels"]
    assert ch["phone_platform/z"]["din4150_3"]["limit_mm_s"] == pytest.approx(20.0)
    assert ch["phone_platform/z"]["din4150_3"]["verdict"] == "below"
    for a in "xy":
        d = ch[f"phone_platform/{a}"]["din4150_3"]
        assert d["verdict"] == "not judged" and d["limit_mm_s"] is None and NOT_JUDGED_FLOOR_SLAB in d["notes"]
    assert rep["worst"]["din4150_3_channel"] == "phone_platform/z"
