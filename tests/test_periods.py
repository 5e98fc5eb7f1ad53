"""DIN 4150-2 over day and night periods of the local clock: a 26 h record of clock cycles whose
KB_FTr and verdicts are derived by hand."""
import datetime as dt
import math
from zoneinfo import ZoneInfo

import pytest

from railvib.monitoring.periods import PeriodAssessor, period_of, zone

TZ = ZoneInfo("Europe/Berlin")


def cycles(start_local, hours, value_at):
    """(UTC start [s], {z: KB_FTi}) of every 30 s cycle for ``hours`` from ``start_local``."""
    t0 = start_local.timestamp()
    for i in range(int(hours * 120)):
        t = t0 + 30.0 * i
        yield t, {"z": value_at(dt.datetime.fromtimestamp(t, TZ))}


def trams(local):
    """A tram cycle (KB_FTi 0.3) every 10 min from 06:00 to 22:00, every 20 min at night; else 0.05."""
    step = 10 if 6 <= local.hour < 22 else 20
    return 0.3 if local.minute % step == 0 and local.second == 0 else 0.05


def test_period_boundaries_in_local_time():
    assert period_of(dt.datetime(2026, 3, 2, 5, 59, 30, tzinfo=TZ).timestamp(), TZ)[:2] == ("night", dt.date(2026, 3, 1))
    assert period_of(dt.datetime(2026, 3, 2, 6, 0, tzinfo=TZ).timestamp(), TZ)[:2] == ("day", dt.date(2026, 3, 2))
    assert period_of(dt.datetime(2026, 3, 2, 22, 0, tzinfo=TZ).timestamp(), TZ)[:2] == ("night", dt.date(2026, 3, 2))
    with pytest.raises(ValueError, match="Mars/Olympus"):
        zone("Mars/Olympus")


def test_26_hours_of_tram_traffic_day_and_night_kb_ftr():
    """Monday 2 March 2026 05:00 to Tuesday 07:00, Berlin time, surface trams, residential area.
    Day: 96 tram cycles of the 1920 → KB_FTr = 0.3 sqrt(96/1920) = 0.0671 <= A_r 0.07 × 1.5: met.
    Night: 24 tram cycles of the 960 → 0.3 sqrt(24/960) = 0.0474 <= 0.075, KB_Fmax 0.3 > A_u 0.15:
    met on A_r. The 0.05 cycles enter as 0 (0.1 rule). The partial night before 06:00 and the day
    after Tuesday 06:00 are not complete."""
    a = PeriodAssessor("Europe/Berlin", "residential", "surface_tram")
    done = []
    for t, m in cycles(dt.datetime(2026, 3, 2, 5, 0, tzinfo=TZ), 26, trams):
        done += a.add_cycle(t, m)
    assert [(v.period, v.date, v.complete) for v in done] == [
        ("night", "2026-03-01", True), ("day", "2026-03-02", True), ("night", "2026-03-02", True)]
    first_night, day, night = done
    assert first_night.coverage == pytest.approx(1 / 8)
    assert day.coverage == pytest.approx(1.0) and night.coverage == pytest.approx(1.0)
    assert day.kb_ftr["z"] == pytest.approx(0.3 * math.sqrt(96 / 1920))
    assert day.kb_fmax["z"] == 0.3 and day.verdict["z"] == "met"
    assert night.kb_ftr["z"] == pytest.approx(0.3 * math.sqrt(24 / 960))
    assert night.verdict["z"] == "met" and "A_r" in night.reason["z"]
    running = a.current()
    assert running.period == "day" and not running.complete and running.coverage == pytest.approx(1 / 16)


def test_the_same_traffic_from_a_general_source_weights_the_rest_hours():
    """Events of KB_FTi 0.31 on the tram timetable, residential area, day. General source: 06–07 and
    19–22 are rest hours on a working day (4 h: 24 of the 96 event cycles) and count twice:
    KB_FTr = 0.31 sqrt((72 + 2·24) / 1920) = 0.0775 > A_r 0.07 with KB_Fmax 0.31 > A_u 0.15 × 1.15:
    not met. A road (no rest-hours weight): 0.31 sqrt(96/1920) = 0.0693 <= 0.07: met. On a holiday
    the whole day counts twice: 0.31 sqrt(192/1920) = 0.098."""
    def day_run(source="general", holidays=()):
        a = PeriodAssessor("Europe/Berlin", "residential", source, holidays=holidays)
        out = []
        for t, m in cycles(dt.datetime(2026, 3, 2, 6, 0, tzinfo=TZ), 16.5,
                           lambda local: 0.31 if trams(local) == 0.3 else 0.05):
            out += a.add_cycle(t, m)
        return out[0]
    v = day_run()
    assert v.kb_ftr["z"] == pytest.approx(0.31 * math.sqrt(120 / 1920))
    assert v.verdict["z"] == "not met" and v.overall == "not met"
    road = day_run("road")
    assert road.kb_ftr["z"] == pytest.approx(0.31 * math.sqrt(96 / 1920)) and road.overall == "met"
    h = day_run(holidays=["2026-03-02"])
    assert h.kb_ftr["z"] == pytest.approx(0.31 * math.sqrt(192 / 1920))


def test_a_night_across_the_daylight_saving_change_keeps_t_r():
    """Night of 28/29 March 2026 in Berlin (clocks 02:00 → 03:00): 7 h of cycles, T_r stays 8 h, so
    the coverage is 7/8 and KB_FTr counts the measured cycles over 8 h."""
    a = PeriodAssessor("Europe/Berlin", "residential", "surface_tram")
    start = dt.datetime(2026, 3, 28, 22, 0, tzinfo=TZ).timestamp()
    end = dt.datetime(2026, 3, 29, 6, 0, tzinfo=TZ).timestamp()
    n = int((end - start) / 30)
    assert n == 7 * 120
    out = []
    for i in range(n + 1):
        out += a.add_cycle(start + 30 * i, {"z": 0.3 if i % 40 == 0 else 0.0})
    night = out[0]
    assert night.period == "night" and night.coverage == pytest.approx(7 / 8)
    assert night.kb_ftr["z"] == pytest.approx(0.3 * math.sqrt(21 / 960))
