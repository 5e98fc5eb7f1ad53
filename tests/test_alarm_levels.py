"""Alarm levels as monitors have them: several levels per sensor, a minimum duration above a level,
per-sensor overrides, the level in the alarm; bad levels are named errors."""
import numpy as np
import pytest

from railvib.monitoring.alarm_rules import AlarmRule, parse_levels, parse_overrides
from railvib.monitoring.comparator import ChunkIn, Comparator, ComparatorSettings
from railvib.monitoring.comparator_params import ParamError, settings_from_params
from railvib.monitoring.episodes import ALARM, CLEAR, WARNING, Episode

FS = 1000.0


def steps(ep, values, dt=0.1, limit=1.0):
    """Feed one value per step of dt [s]; returns the events with their step index."""
    out = []
    for k, v in enumerate(values):
        out += [(k, e) for e in ep.update(k * dt, (k + 1) * dt, v, limit, 10.0)]
    return out


def test_three_levels_fire_once_each_in_order_with_their_severity():
    ep = Episode(levels=(0.5, 0.8, 1.0), hold_s=0.3)
    ev = steps(ep, [0.1, 0.6, 0.7, 0.9, 1.2, 1.1, 0.9, 0.1, 0.1, 0.1, 0.1])
    assert [(k, e.severity, e.level) for k, e in ev[:3]] == [(1, WARNING, 0.5), (3, WARNING, 0.8), (4, ALARM, 1.0)]
    assert [e.limit for _, e in ev[:3]] == pytest.approx([0.5, 0.8, 1.0])
    k, clear = ev[3]
    assert clear.severity == CLEAR and clear.value == pytest.approx(1.2) and clear.level == 1.0
    assert len(ev) == 4 and len({e.episode_id for _, e in ev}) == 1


def test_a_jump_over_several_levels_reports_the_highest():
    ep = Episode(levels=(0.5, 0.8, 1.0))
    ev = steps(ep, [0.0, 1.5])
    assert [(e.severity, e.level) for _, e in ev] == [(ALARM, 1.0)]


def test_minimum_duration_above_a_level():
    """min_duration 0.5 s with 0.1 s steps: 4 steps above do not fire, the 5th step above does, and
    the alarm is stamped where the excursion began."""
    ep = Episode(levels=(1.0,), min_duration_s=0.5, hold_s=0.0)
    assert steps(ep, [0.0, 1.5, 1.5, 1.5, 1.5, 0.0]) == []
    ep = Episode(levels=(1.0,), min_duration_s=0.5, hold_s=0.0)
    ev = steps(ep, [0.0, 1.5, 1.5, 1.5, 1.5, 1.5, 0.0])
    assert [(k, e.severity) for k, e in ev][:1] == [(5, ALARM)]
    assert ev[0][1].t_s == pytest.approx(0.1)


@pytest.mark.parametrize("bad", [(0.8, 0.5), (0.5, 0.5), (), (0.0, 1.0), (-0.2,)])
def test_levels_not_increasing_are_refused(bad):
    with pytest.raises(ValueError, match="increasing"):
        AlarmRule(bad)


def test_levels_and_overrides_parsed_and_errors_named():
    assert parse_levels("0.5, 0.8,1.0") == (0.5, 0.8, 1.0)
    default = AlarmRule((0.8, 1.0))
    o = parse_overrides(["geo_top=0.5,0.8,1.0", "geo_b=;min_duration_s=0.2"], default)
    assert o["geo_top"] == AlarmRule((0.5, 0.8, 1.0)) and o["geo_b"] == AlarmRule((0.8, 1.0), 0.2)
    with pytest.raises(ValueError, match=r"alarm_overrides\[0\].*<sensor_id>=<levels>"):
        parse_overrides(["geo_top"], default)
    with pytest.raises(ValueError, match=r"alarm_overrides\[1\].*increasing"):
        parse_overrides(["a=0.5", "b=1.0,0.9"], default)
    with pytest.raises(ValueError, match=r"unknown key 'hold'"):
        parse_overrides(["a=0.5;hold=3"], default)


def run(settings, sensor, amp):
    """A 2 s, 8 Hz sine burst of ``amp`` m/s (line 2 foundation limit at 8 Hz: 5 mm/s)."""
    c = Comparator(settings)
    t = np.arange(int(12 * FS)) / FS
    v = (amp * np.sin(2 * np.pi * 8 * t) * ((t > 4) & (t < 6)))[None, :]
    out = []
    for k, i in enumerate(range(0, v.shape[1], 50)):
        out += c.process(ChunkIn(sensor, 100.0 + i / FS, FS, ["z"], v[:, i:i + 50], k))[0]
    return [a for a in out if a.standard == "DIN 4150-3"]


def test_per_sensor_override_and_the_level_in_the_alarm():
    """3 mm/s: 60 % of 5 mm/s. The default levels (0.8, 1.0) say nothing; a sensor with 0.5 warns at
    50 % (2.5 mm/s), its text says the level."""
    s = settings_from_params({"alarm_overrides": ["geo_top=0.5,0.8,1.0"]})
    assert run(s, "geo_found", 3e-3) == []
    al = run(s, "geo_top", 3e-3)
    w = [a for a in al if a.severity == WARNING]
    assert len(w) == 1 and w[0].level == 0.5 and w[0].limit == pytest.approx(2.5e-3)
    assert "level 50 %" in w[0].text and "2.50 mm/s" in w[0].text
    al = run(s, "geo_top", 6e-3)   # 120 %: one ALARM at level 100 %
    assert [(a.severity, a.level) for a in al if a.severity != CLEAR] == [(ALARM, 1.0)]


def test_default_levels_from_the_parameters():
    s = settings_from_params({"alarm_levels": "0.5,0.8,1.0", "alarm_min_duration_s": 0.0})
    al = run(s, "g", 4.2e-3)      # 84 %: WARNING at 80 % (the 50 % level is passed in the same step or before)
    assert max(a.level for a in al if a.severity == WARNING) == 0.8 and ALARM not in {a.severity for a in al}


@pytest.mark.parametrize("params, name", [
    ({"alarm_levels": "0.9,0.5"}, "alarm_levels"), ({"alarm_min_duration_s": -1.0}, "alarm_min_duration_s"),
    ({"time_zone": "Europe/Atlantis"}, "time_zone"), ({"interval_s": 2.0}, "interval_s"),
    ({"interval_s": 1201.0}, "interval_s"), ({"period": "dusk"}, "period"),
    ({"alarm_overrides": ["x=0.5,0.4"]}, "alarm_overrides"), ({"working_range": "road"}, "working_range"),
    ({"snapshot_pre_s": -1.0}, "snapshot_pre_s"), ({"snapshot_on": "always"}, "snapshot_on")])
def test_bad_parameters_are_named(params, name):
    with pytest.raises(ParamError) as e:
        settings_from_params(params)
    assert e.value.param == name and f"parameter '{name}'" in str(e.value)
    assert "\n" not in str(e.value)


def test_a_campaign_with_a_bad_time_zone_fails_at_load_naming_the_field(tmp_path):
    from railvib.campaign import load_campaign
    from railvib.config import ConfigError
    p = tmp_path / "c.yaml"
    p.write_text("campaign: x\nnodes:\n  - name: comparator\n    node: comparator\n"
                 "    params: {time_zone: Europe/Atlantis}\n")
    with pytest.raises(ConfigError) as e:
        load_campaign(p)
    assert "nodes[0].params.time_zone" in str(e.value) and "Europe/Atlantis" in str(e.value)


def test_each_comparator_numbers_its_alarm_episodes_from_one_whatever_ran_before_in_the_process():
    """Two bursts above the DIN 4150-3 limit, 10 s apart, one on each axis: every episode of the
    comparator (both standards, both axes) in one numbering 1, 2, ..., and a second comparator in
    the same process numbers its own from 1 again."""
    def ids(comp):
        t = np.arange(int(20 * FS)) / FS
        v = np.zeros((2, t.size))
        for row, t_b in ((0, 2.0), (1, 12.0)):  # 10 Hz bursts of 20 mm/s (limit 5 mm/s at 10 Hz)
            on = (t >= t_b) & (t < t_b + 0.5)
            v[row, on] = 0.02 * np.sin(2 * np.pi * 10 * t[on])
        n, got = 50, []
        for k, i in enumerate(range(0, t.size, n)):
            alarms, _, _ = comp.process(ChunkIn("g", i / FS, FS, ["z", "x"], v[:, i:i + n], k))
            got += [(a.episode_id, a.axis, a.standard) for a in alarms if a.severity in (WARNING, ALARM)]
        return got

    first = ids(Comparator(ComparatorSettings()))
    assert ("DIN 4150-3" in {s for _, _, s in first}) and {a for _, a, _ in first} == {"z", "x"}
    assert sorted({e for e, _, _ in first}) == list(range(1, len({e for e, _, _ in first}) + 1))
    assert [e for e, _, _ in first] == sorted(e for e, _, _ in first)  # numbered in the order they begin
    assert ids(Comparator(ComparatorSettings())) == first
