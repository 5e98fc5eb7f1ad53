"""DIN 4150-2 over real time: day and night assessment periods from the local clock.

The standard assesses a day (06–22 local time, T_r = 16 h) and a night (22–06, T_r = 8 h) as a
whole: KB_Fmax is the largest KB_F of the period, KB_FTr = sqrt((1/T_r) Σ_i w_i · 30 s · KB_FTi²)
over its clock cycles (a cycle maximum <= 0.1 enters as 0; w_i = 2 in the rest hours for sources
that weight them, else 1). A monitor that runs for days feeds every complete 30 s cycle to
:class:`PeriodAssessor`, which publishes the verdict of a period when the period ends (and that of
the running period on demand), per axis.

Cycles the monitor did not measure (down, gaps) are counted as quiet (KB_FTi = 0) and reported as
``coverage`` < 1, so a verdict over a partly measured period says so. A night that crosses a
daylight-saving change still has T_r = 8 h (the standard's reference time), its cycles as measured.
"""
from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from railvib.standards import din4150_2

DAY_START_H = 6    #: day 06:00–22:00 local time
NIGHT_START_H = 22


def zone(name: str) -> ZoneInfo:
    """The IANA time zone ``name`` (e.g. Europe/Berlin); ValueError naming it if it does not exist."""
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError, TypeError):
        raise ValueError(f"time zone {name!r}: not a known IANA time zone (e.g. Europe/Berlin, UTC)") from None


def period_of(t_s: float, tz: ZoneInfo) -> tuple[str, dt.date, dt.datetime]:
    """(``day`` | ``night``, the local date the period starts on, its local start) of UTC time t_s [s]."""
    local = dt.datetime.fromtimestamp(t_s, tz)
    if DAY_START_H <= local.hour < NIGHT_START_H:
        start = local.replace(hour=DAY_START_H, minute=0, second=0, microsecond=0)
        return "day", local.date(), start
    d = local.date() if local.hour >= NIGHT_START_H else local.date() - dt.timedelta(days=1)
    start = dt.datetime.combine(d, dt.time(NIGHT_START_H), tz)
    return "night", d, start


@dataclass
class PeriodVerdict:
    """DIN 4150-2 over one assessment period, per axis."""
    period: str                    # day | night
    date: str                      # local date the period starts on (ISO)
    start_s: float                 # UTC [s]
    end_s: float                   # UTC [s]
    complete: bool                 # the period has ended (False: the running period so far)
    coverage: float                # measured cycles / cycles of T_r [-]
    kb_fmax: dict = field(default_factory=dict)     # axis → KB_Fmax [-]
    kb_ftr: dict = field(default_factory=dict)      # axis → KB_FTr [-]
    kb_ftm: dict = field(default_factory=dict)      # axis → KB_FTm over the period's measured cycles [-]
    verdict: dict = field(default_factory=dict)     # axis → "met" | "not met" | "undetermined"
    reason: dict = field(default_factory=dict)
    investigate: dict = field(default_factory=dict)  # axis → night rail KB_FTi above the value
    limits: dict = field(default_factory=dict)

    @property
    def overall(self) -> str:
        """'not met' if any axis is not met, 'met' if every axis is, else 'undetermined'."""
        v = set(self.verdict.values())
        return "not met" if "not met" in v else ("met" if v == {"met"} else "undetermined")


class PeriodAssessor:
    """Feeds complete 30 s clock cycles, returns the verdicts of periods as they end.

    ``holidays``: local dates (ISO strings) weighted like Sundays in the rest hours.
    """

    def __init__(self, time_zone: str, area, source, holidays=()):
        self.tz = zone(time_zone)
        self.area, self.source = area, source
        self.holidays = {dt.date.fromisoformat(str(h)) for h in holidays}
        self._key = None
        self._acc = None

    def _new(self, period, date, start):
        end = start + dt.timedelta(hours=16 if period == "day" else 8)
        return {"period": period, "date": date, "start": start, "end": end, "n": 0,
                "sum": {}, "max": {}, "maxima": {}}

    def add_cycle(self, t_start_s: float, cycle_maxima: dict) -> list[PeriodVerdict]:
        """One complete clock cycle starting at UTC ``t_start_s`` [s]: axis → KB_FTi [-]."""
        if not math.isfinite(t_start_s):
            raise ValueError(f"cycle start {t_start_s}: expected a finite UTC time in s")
        period, date, start = period_of(t_start_s, self.tz)
        out = []
        if self._key is not None and self._key != (period, date):
            out.append(self._verdict(complete=True))
            self._acc = None
        if self._acc is None:
            self._key = (period, date)
            self._acc = self._new(period, date, start)
        a = self._acc
        lim = din4150_2.limits(self.area, period, self.source)
        local = dt.datetime.fromtimestamp(t_start_s, self.tz)
        sunday = local.weekday() == 6 or local.date() in self.holidays
        w = (din4150_2.REST_HOURS_WEIGHT if lim.rest_hours_weighted and period == "day"
             and din4150_2.in_rest_hours(local.hour + local.minute / 60.0, sunday) else 1.0)
        a["n"] += 1
        for axis, x in cycle_maxima.items():
            if not math.isfinite(x):
                continue
            counted = x if x > din4150_2.CYCLE_THRESHOLD else 0.0
            a["sum"][axis] = a["sum"].get(axis, 0.0) + w * din4150_2.CYCLE_S * counted * counted
            a["max"][axis] = max(a["max"].get(axis, 0.0), x)
            a["maxima"].setdefault(axis, []).append(x)
        return out

    def current(self) -> PeriodVerdict | None:
        """The running period's verdict so far (``complete`` False); None before the first cycle."""
        return self._verdict(complete=False) if self._acc is not None else None

    def _verdict(self, complete: bool) -> PeriodVerdict:
        a = self._acc
        period = a["period"]
        t_r = din4150_2.REFERENCE_PERIOD_S[period]
        lim = din4150_2.limits(self.area, period, self.source)
        v = PeriodVerdict(period, a["date"].isoformat(), a["start"].timestamp(), a["end"].timestamp(), complete,
                          coverage=a["n"] * din4150_2.CYCLE_S / t_r,
                          limits={"a_u": lim.a_u, "a_o": lim.a_o, "a_r": lim.a_r,
                                  "a_o_is_criterion": lim.a_o_is_criterion})
        for axis in a["max"]:
            ftr = math.sqrt(a["sum"][axis] / t_r)
            res = din4150_2.assess(a["max"][axis], ftr, lim, period=period, cycle_maxima=a["maxima"][axis])
            v.kb_fmax[axis], v.kb_ftr[axis] = a["max"][axis], ftr
            v.kb_ftm[axis] = din4150_2.kb_ftm(a["maxima"][axis])
            v.verdict[axis], v.reason[axis], v.investigate[axis] = res.verdict, res.reason, res.investigate
        return v
