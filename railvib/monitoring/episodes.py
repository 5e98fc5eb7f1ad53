"""Alarm episodes: one alarm per exceedance, hysteresis, a clear when it ends, no flood.

An :class:`Episode` watches one quantity (e.g. PPV of sensor geo_1 axis z against DIN 4150-3).
Each evaluation step gives the value and the limit in force. Levels, as vibration monitors have
them: fractions of the limit, increasing (default 0.8 and 1.0; e.g. 0.5, 0.8, 1.0). A level below 1
is a WARNING, a level of 1 or more an ALARM (capped at ``max_severity``: an advisory limit never
alarms).

- ratio = value / limit. A level fires once per episode when the ratio has been above it in every
  step for at least ``min_duration_s`` of sample time (0: the first step above); a step that reaches
  several levels reports only the highest. The event is stamped at the first sample above the level
  in the first step above it; it says the level (:attr:`EpisodeEvent.level`).
- The episode clears when the ratio has stayed below ``clear_fraction`` × the lowest level for
  ``hold_s`` of sample time; the CLEAR carries the episode's largest value.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

INFO, WARNING, ALARM, CLEAR = 0, 1, 2, 3  # = VibrationAlarm.SEVERITY_*


def check_levels(levels, where: str = "alarm levels") -> tuple:
    """``levels`` as a tuple of floats; ValueError naming ``where`` unless 0 < l1 < l2 < ... (at most 10)."""
    try:
        lv = tuple(float(x) for x in levels)
    except (TypeError, ValueError):
        raise ValueError(f"{where} {levels!r}: expected increasing fractions of the limit, e.g. 0.5,0.8,1.0") from None
    if not lv or len(lv) > 10 or not all(0 < x < 100 for x in lv) or any(b <= a for a, b in zip(lv, lv[1:])):
        raise ValueError(f"{where} {', '.join(f'{x:g}' for x in lv) or '(none)'}: expected 1 to 10 increasing "
                         "fractions of the limit above 0, e.g. 0.5,0.8,1.0")
    return lv


@dataclass
class EpisodeEvent:
    severity: int
    episode_id: int
    t_s: float          # sample time of the first exceeding sample (CLEAR: the end)
    value: float
    limit: float        # the threshold crossed: level × limit (CLEAR: the limit at the peak)
    frequency_hz: float
    level: float = 1.0  # the level crossed, as a fraction of the limit [-] (CLEAR: the highest fired)


class Episode:
    def __init__(self, warning_fraction: float = 0.8, clear_fraction: float = 0.7, hold_s: float = 2.0,
                 max_severity: int = ALARM, levels=None, min_duration_s: float = 0.0, ids=None):
        """``ids``: the iterator numbering the episodes (shared by the episodes of one comparator,
        so its alarms have one numbering from 1; default: this episode's own, from 1)."""
        if not (0 < warning_fraction <= 1 and 0 < clear_fraction < 1 and hold_s >= 0 and min_duration_s >= 0):
            raise ValueError("episode: expected 0 < warning_fraction <= 1, 0 < clear_fraction < 1, hold_s >= 0, "
                             "min_duration_s >= 0")
        self.clear_fraction, self.hold_s, self.min_duration_s = clear_fraction, hold_s, min_duration_s
        self.max_severity = max_severity  # WARNING: the limit is advisory, never an ALARM
        self.levels = check_levels(levels) if levels is not None else (
            (warning_fraction, 1.0) if warning_fraction < 1 else (1.0,))
        self.level = 0                    # 0: no episode; else 1 + index of the highest level fired
        self.episode_id = 0
        self._ids = ids if ids is not None else itertools.count(1)
        self._quiet_since = None
        self._above_since = [None] * len(self.levels)   # (start of the first step above, its stamp)
        self._max = (0.0, 0.0, 0.0)   # value, limit, frequency of the episode's peak

    @property
    def warning_fraction(self) -> float:
        return self.levels[0]

    def severity_of(self, level: float) -> int:
        return min(WARNING if level < 1.0 else ALARM, self.max_severity)

    def update(self, t_s: float, t_end_s: float, value: float, limit: float, frequency_hz: float,
               first_above=None) -> list[EpisodeEvent]:
        """Evaluate one step covering [t_s, t_end_s].

        ``first_above(threshold)`` → time of the first sample above ``threshold`` in the step
        (for the event stamp); without it the event is stamped ``t_s``.
        """
        out = []
        ratio = value / limit if limit > 0 else 0.0
        if self.level > 0 and value >= self._max[0]:   # equal: the same peak judged again (its whole half cycle)
            self._max = (value, limit, frequency_hz)
        fire = None
        for i, lv in enumerate(self.levels):
            if ratio > lv:
                if self._above_since[i] is None:
                    self._above_since[i] = (t_s, first_above(lv * limit) if first_above else t_s)
                if i >= self.level and t_end_s - self._above_since[i][0] >= self.min_duration_s - 1e-9:
                    fire = i
            else:
                self._above_since[i] = None
        if fire is not None:
            if self.level == 0:
                self.episode_id = next(self._ids)
                self._max = (value, limit, frequency_hz)
            self.level = fire + 1
            lv = self.levels[fire]
            out.append(EpisodeEvent(self.severity_of(lv), self.episode_id, self._above_since[fire][1], value,
                                    lv * limit, frequency_hz, lv))
        if self.level > 0:
            if ratio < self.clear_fraction * self.levels[0]:
                if self._quiet_since is None:
                    self._quiet_since = t_s
                if t_end_s - self._quiet_since >= self.hold_s:
                    v, lim, f = self._max
                    out.append(EpisodeEvent(CLEAR, self.episode_id, t_end_s, v, lim, f, self.levels[self.level - 1]))
                    self.level = 0
                    self._quiet_since = None
            else:
                self._quiet_since = None
        return out


def set_levels(ep: Episode, levels, max_severity: int) -> None:
    """New levels for a running episode (e.g. the DIN 4150-2 period changed); the episode goes on."""
    lv = check_levels(levels)
    if lv != ep.levels:
        ep.levels = lv
        ep._above_since = [None] * len(lv)
        ep.level = min(ep.level, len(lv))
    ep.max_severity = max_severity
