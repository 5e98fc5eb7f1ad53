"""The rule of a PREDICTED DIN 4150-3 alarm, written once for the nodes that raise it (simulator,
comparator).

A predicted PPV [m/s] above the DIN 4150-3 guideline at its dominant frequency is an exceedance;
with the prediction's interval (railvib.prediction.uncertainty) it is said where in the interval
the guideline falls:

* ``"low"``: even the interval's low end exceeds it (an ALARM: exceeded whatever the inputs);
* ``"centre"``: the central prediction exceeds it, the low end does not (an ALARM);
* ``"high"``: only the high end exceeds it (a WARNING: possible with the plausible inputs);
* ``None``: no exceedance (nor of the high end).
"""
from __future__ import annotations

import dataclasses
import math

from railvib.evaluation import EvaluationSettings, ppv_limit_m_s

ALARM, WARNING = "alarm", "warning"


def exceeded_at(ppv_m_s: float, limit_m_s: float, interval_m_s=None) -> str | None:
    """Where the guideline ``limit_m_s`` is exceeded: "low" | "centre" | "high" | None (see the module
    docstring); ``interval_m_s`` (low, high) [m/s] or None (the central value alone)."""
    lo, hi = interval_m_s if interval_m_s is not None else (math.nan, math.nan)
    if math.isfinite(lo) and lo > limit_m_s:
        return "low"
    if ppv_m_s > limit_m_s:
        return "centre"
    if math.isfinite(hi) and hi > limit_m_s:
        return "high"
    return None


@dataclasses.dataclass(frozen=True)
class PredictedAlarm:
    """What a PREDICTED VibrationAlarm says (SI units): severity ALARM or WARNING, the DIN 4150-3
    class, the receiver, its PPV [m/s], the limit [m/s] at the dominant frequency [Hz], where in the
    interval it is exceeded, and the text."""
    severity: str
    standard: str
    clause: str
    receiver: str
    ppv_m_s: float
    limit_m_s: float
    frequency_hz: float
    exceeded_at: str
    text: str
    interval_m_s: tuple | None = None   # (low, high) [m/s] of the prediction's interval; None: none


def predicted_alarm(receiver: str, ppv_m_s: float, frequency_hz: float, settings: EvaluationSettings,
                    circumstances: str, interval_m_s=None, confidence: float = 0.9) -> PredictedAlarm | None:
    """The alarm of a predicted PPV at ``receiver``, or None. ``circumstances``: what was predicted
    (e.g. "t2006 at 30 km/h over step_up 1 mm"); ``interval_m_s`` (low, high) of its ``confidence``."""
    limit = ppv_limit_m_s(frequency_hz, settings)
    where = exceeded_at(ppv_m_s, limit, interval_m_s)
    if where is None:
        return None
    severity = WARNING if where == "high" else ALARM
    iv = ""
    if interval_m_s is not None and not all(math.isfinite(x) for x in interval_m_s):
        interval_m_s = None
    if interval_m_s is not None:
        lo, hi = interval_m_s
        iv = (f" ({confidence * 100:.0f} %: {lo * 1e3:.2f}–{hi * 1e3:.2f} mm/s; exceeded "
              + {"low": "even at its low end", "centre": "at the central value",
                 "high": "only at its high end"}[where] + ")")
    text = (f"PREDICTED {severity.upper()} DIN 4150-3 {settings.din4150_3_class}: {receiver} PPV {ppv_m_s * 1e3:.2f} "
            f"mm/s{iv} at {frequency_hz:.1f} Hz, limit {limit * 1e3:.2f} mm/s ({circumstances})")
    return PredictedAlarm(severity, "DIN 4150-3", settings.din4150_3_class, receiver, float(ppv_m_s), float(limit),
                          float(frequency_hz), where, text,
                          None if interval_m_s is None else (float(interval_m_s[0]), float(interval_m_s[1])))
