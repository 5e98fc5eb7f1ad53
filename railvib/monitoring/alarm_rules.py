"""Alarm rules as vibration monitors have them: levels per sensor, a minimum duration, overrides.

A rule is a list of increasing levels (fractions of the guideline value: 0.5, 0.8, 1.0 = 50 %,
80 %, 100 %) and a minimum duration [s] the value must stay above a level before it fires
(:class:`railvib.monitoring.episodes.Episode` does the counting). The comparator has one default
rule (parameters ``alarm_levels``, ``alarm_min_duration_s``) and per-sensor overrides (parameter
``alarm_overrides``, one string per sensor)::

    alarm_overrides: ["geo_top=0.5,0.8,1.0", "geo_found=0.8,1.0;min_duration_s=0.2"]
"""
from __future__ import annotations

from dataclasses import dataclass

from railvib.monitoring.episodes import check_levels

MAX_MIN_DURATION_S = 60.0


@dataclass(frozen=True)
class AlarmRule:
    levels: tuple = (0.8, 1.0)      # fractions of the limit, increasing [-]
    min_duration_s: float = 0.0     # time above a level before it fires [s]

    def __post_init__(self):
        object.__setattr__(self, "levels", check_levels(self.levels))
        check_min_duration(self.min_duration_s)


def check_min_duration(x, where: str = "alarm min_duration_s") -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{where} {x!r}: expected a duration in s from 0 to {MAX_MIN_DURATION_S:g}") from None
    if not 0 <= x <= MAX_MIN_DURATION_S:
        raise ValueError(f"{where} {x!r}: expected a duration in s from 0 to {MAX_MIN_DURATION_S:g}")
    return x


def parse_levels(text: str, where: str = "alarm_levels") -> tuple:
    """'0.5,0.8,1.0' → (0.5, 0.8, 1.0); ValueError naming ``where``."""
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{where} {text!r}: expected increasing fractions of the limit, e.g. 0.5,0.8,1.0") from None
    return check_levels(vals, f"{where}")


def parse_overrides(entries, default: AlarmRule, where: str = "alarm_overrides") -> dict:
    """Per-sensor rules from strings ``<sensor_id>=<levels>[;min_duration_s=<s>]`` (see the module);
    ValueError naming the entry."""
    out = {}
    for i, e in enumerate(entries or ()):
        name = f"{where}[{i}]"
        sid, sep, rest = str(e).partition("=")
        sid = sid.strip()
        if not sep or not sid:
            raise ValueError(f"{name} {e!r}: expected <sensor_id>=<levels>[;min_duration_s=<s>], "
                             "e.g. geo_top=0.5,0.8,1.0")
        if sid in out:
            raise ValueError(f"{name} {e!r}: sensor {sid!r} has an override already")
        parts = rest.split(";")
        levels = parse_levels(parts[0], name) if parts[0].strip() else default.levels
        md = default.min_duration_s
        for p in parts[1:]:
            k, _, v = p.partition("=")
            if k.strip() != "min_duration_s":
                raise ValueError(f"{name} {e!r}: unknown key {k.strip()!r}; expected min_duration_s=<s>")
            md = check_min_duration(v.strip(), name + " min_duration_s")
        out[sid] = AlarmRule(levels, md)
    return out
