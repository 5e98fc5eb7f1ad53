"""Watching a defect grow: the passages of each period inverted to a height, the heights over the
days to a trend, a maintenance warning when it grows or passes an action height.

Used live by the comparator node (with a site file) and usable offline. Each measured passage
(speed from its axle impacts, PPV per receiver) is added; once ``passages_per_estimate`` passages
of one period (``period_s``, a day by default) are in, they are inverted
(railvib.prediction.inversion.invert_height) and the dated estimate is kept — in memory and, with
``state_path``, appended as a JSON line, so a restarted node keeps the history; then
railvib.prediction.inversion.defect_trend over all estimates decides the warning.
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib

from railvib.prediction.inversion import (ForwardModel, HeightEstimate, Observation, defect_trend,
                                          invert_height)


@dataclasses.dataclass
class WatchResult:
    """What adding a passage produced: a new estimate (or None), the trend (or None), the warning
    text ("" if none) and whether it is new (the previous estimate raised none)."""
    estimate: HeightEstimate | None = None
    trend: object = None
    warning: str = ""
    new_warning: bool = False


class DefectWatch:
    """Height estimates of one defect (``defect_type``) over time from measured passages."""

    def __init__(self, mob, defect_type: str, passages_per_estimate: int = 5, period_s: float = 86400.0,
                 action_height_m: float | None = None, state_path=None, model: ForwardModel | None = None):
        if passages_per_estimate < 2:
            raise ValueError(f"passages_per_estimate must be >= 2, got {passages_per_estimate}")
        if not (math.isfinite(period_s) and period_s > 0):
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.mob, self.defect_type = mob, defect_type
        self.n, self.period_s, self.action_height_m = int(passages_per_estimate), float(period_s), action_height_m
        self.model = model or ForwardModel(mob)
        self.state_path = pathlib.Path(state_path) if state_path else None
        self.pending: list[Observation] = []
        self.dated: list[tuple[float, HeightEstimate]] = []
        self._period = None
        self._warned = ""
        if self.state_path is not None and self.state_path.is_file():
            for line in self.state_path.read_text().splitlines():
                if line.strip():
                    d = json.loads(line)
                    self.dated.append((d["time_s"], HeightEstimate(d["type"], d["height_m"], d["low_m"], d["high_m"],
                                                                   d["passages"], d["per_passage_m"],
                                                                   d["rms_residual_db"], d["open_low"], d["open_high"],
                                                                   d.get("sigma_ln_stat") or math.inf)))

    def add(self, obs: Observation) -> WatchResult:
        """Add a measured passage (its start_s on the sample clock [s])."""
        period = math.floor(obs.start_s / self.period_s)
        if self._period is not None and period != self._period:
            self.pending = []           # a new period starts: an incomplete one is not estimated
        self._period = period
        self.pending.append(obs)
        if len(self.pending) < self.n:
            return WatchResult()
        est = invert_height(self.pending, self.mob, self.defect_type, self.model)
        t = sum(o.start_s for o in self.pending) / len(self.pending)
        self.pending = []
        self.dated.append((t, est))
        if self.state_path is not None:
            self.state_path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.state_path, "a") as fh:
                fh.write(json.dumps({"time_s": t, "type": est.defect_type, "height_m": est.height_m,
                                     "low_m": est.low_m, "high_m": est.high_m, "passages": est.passages,
                                     "per_passage_m": est.per_passage_m, "rms_residual_db": est.rms_residual_db,
                                     "open_low": est.open_low, "open_high": est.open_high,
                                     "sigma_ln_stat": est.sigma_ln_stat if math.isfinite(est.sigma_ln_stat) else None})
                         + "\n")
        res = WatchResult(estimate=est)
        try:
            res.trend = defect_trend(self.dated, action_height_m=self.action_height_m)
        except ValueError:              # fewer than 2 closed estimates or less than a day: no trend yet
            return res
        res.warning = res.trend.warning
        res.new_warning = bool(res.warning) and not self._warned   # raised once, until it clears
        self._warned = res.warning
        return res
