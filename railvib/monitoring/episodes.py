"""Alarm episodes: one alarm per exceedance, hysteresis, a clear when it ends, no flood.

An :class:`Episode` watches one quantity (e.g. PPV of sensor geo_1 axis z against DIN 4150-3).
Each evaluation step gives the value and the limit in force. Levels: none < warning < alarm.

- ratio = value / limit. Above ``warning_fraction`` starts an episode with a WARNING; above 1
  an ALARM (a new episode, or the escalation of the running one: once per episode).
- The episode clears when the ratio has stayed below ``clear_fraction`` × ``warning_fraction``
  for ``hold_s`` of sample time; the CLEAR carries the episode's largest value.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

INFO, WARNING, ALARM, CLEAR = 0, 1, 2, 3  # = VibrationAlarm.SEVERITY_*
_episode_ids = itertools.count(1)


@dataclass
class EpisodeEvent:
    severity: int
    episode_id: int
    t_s: float          # sample time of the first exceeding sample (CLEAR: the end)
    value: float
    limit: float
    frequency_hz: float


class Episode:
    def __init__(self, warning_fraction: float = 0.8, clear_fraction: float = 0.7, hold_s: float = 2.0,
                 max_severity: int = ALARM):
        if not (0 < warning_fraction <= 1 and 0 < clear_fraction < 1 and hold_s >= 0):
            raise ValueError("episode: expected 0 < warning_fraction <= 1, 0 < clear_fraction < 1, hold_s >= 0")
        self.warning_fraction, self.clear_fraction, self.hold_s = warning_fraction, clear_fraction, hold_s
        self.max_severity = max_severity  # WARNING: the limit is advisory, never an ALARM
        self.level = 0
        self.episode_id = 0
        self._quiet_since = None
        self._max = (0.0, 0.0, 0.0)   # value, limit, frequency of the episode's peak

    def update(self, t_s: float, t_end_s: float, value: float, limit: float, frequency_hz: float,
               first_above=None) -> list[EpisodeEvent]:
        """Evaluate one step covering [t_s, t_end_s].

        ``first_above(threshold)`` → time of the first sample above ``threshold`` in the step
        (for the event stamp); without it the event is stamped ``t_s``.
        """
        out = []
        ratio = value / limit if limit > 0 else 0.0
        stamp = (lambda thr: first_above(thr) if first_above else t_s)
        if self.level > 0 and value > self._max[0]:
            self._max = (value, limit, frequency_hz)
        if ratio > 1.0 and self.level < 2 and self.max_severity == ALARM:
            if self.level == 0:
                self.episode_id = next(_episode_ids)
                self._max = (value, limit, frequency_hz)
            self.level = 2
            out.append(EpisodeEvent(ALARM, self.episode_id, stamp(limit), value, limit, frequency_hz))
        elif ratio > self.warning_fraction and self.level == 0:
            self.episode_id = next(_episode_ids)
            self._max = (value, limit, frequency_hz)
            self.level = 1
            out.append(EpisodeEvent(WARNING, self.episode_id, stamp(self.warning_fraction * limit), value,
                                    self.warning_fraction * limit, frequency_hz))
        if self.level > 0:
            if ratio < self.clear_fraction * self.warning_fraction:
                if self._quiet_since is None:
                    self._quiet_since = t_s
                if t_end_s - self._quiet_since >= self.hold_s:
                    v, lim, f = self._max
                    out.append(EpisodeEvent(CLEAR, self.episode_id, t_end_s, v, lim, f))
                    self.level = 0
                    self._quiet_since = None
            else:
                self._quiet_since = None
        return out
