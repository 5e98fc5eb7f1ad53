"""The comparator node's parameters (railvib.node_specs) → :class:`ComparatorSettings`, validated.

One function for the node and for ``railvib up`` (which checks a campaign before starting
anything): a bad value raises :class:`ParamError` naming the parameter and the expected value.
"""
from __future__ import annotations

import math
import pathlib

from railvib.monitoring.alarm_rules import AlarmRule, check_min_duration, parse_levels, parse_overrides
from railvib.monitoring.comparator import ComparatorSettings, SensorOptions, check_interval
from railvib.monitoring.snapshots import check_window


class ParamError(ValueError):
    def __init__(self, param: str, message: str):
        super().__init__(f"parameter {param!r}: {message}")
        self.param = param


def _resolve(path: str) -> pathlib.Path:
    """A sensors file: as given, else relative to the repository (campaigns name them so)."""
    p = pathlib.Path(path)
    if p.is_absolute() or p.is_file():
        return p
    root = pathlib.Path(__file__).resolve().parents[2]
    return (root / p) if (root / p).is_file() else p


def sensor_options(files) -> dict:
    """sensor id → SensorOptions from the sensors files (ConfigError naming a bad file and field)."""
    from railvib.acquisition.config import load_device_config
    out = {}
    for f in files:
        for s in load_device_config(_resolve(f)).sensors:
            out[s.id] = SensorOptions(s.location, s.vertical_axis)
    return out


def settings_from_params(p: dict) -> ComparatorSettings:
    """ComparatorSettings of the node parameters ``p`` (defaults for missing ones)."""
    from railvib.evaluation import EvaluationSettings
    from railvib.monitoring import axle_speed
    from railvib.monitoring.periods import zone
    from railvib.node_specs import NODE_PARAMETERS
    d = {k: v[1] for k, v in NODE_PARAMETERS["comparator"].items()}
    d.update(p)
    p = d
    period = p["period"]
    if period not in ("day", "night", "clock"):
        raise ParamError("period", f"{period!r}: expected day, night or clock (the local clock in time_zone)")
    try:
        zone(p["time_zone"])
    except ValueError as exc:
        raise ParamError("time_zone", str(exc)) from None
    try:
        ev = EvaluationSettings(line=p["line"], location=p["location"], duration=p["duration"], area=p["area"],
                                period="day" if period == "clock" else period, source=p["source"])
    except ValueError as exc:
        raise ParamError("line/location/duration/area/source", str(exc)) from None
    try:
        check_interval(p["interval_s"])
    except ValueError as exc:
        raise ParamError("interval_s", str(exc)) from None
    if p["interval_s"] < p["metrics_period_s"]:
        raise ParamError("interval_s", f"{p['interval_s']:g} s: expected at least metrics_period_s "
                                       f"({p['metrics_period_s']:g} s)")
    try:
        md = check_min_duration(p["alarm_min_duration_s"], "alarm_min_duration_s")
        rule = AlarmRule(parse_levels(p["alarm_levels"]), md) if str(p["alarm_levels"]).strip() else (
            AlarmRule((p["warning_fraction"], 1.0) if p["warning_fraction"] < 1 else (1.0,), md))
    except ValueError as exc:
        raise ParamError("alarm_levels" if "alarm_levels" in str(exc) else "alarm_min_duration_s", str(exc)) from None
    try:
        overrides = parse_overrides(p["alarm_overrides"], rule)
    except ValueError as exc:
        raise ParamError("alarm_overrides", str(exc)) from None
    if p["working_range"] not in ("railway", "building"):
        raise ParamError("working_range", f"{p['working_range']!r}: expected railway (4-315 Hz, DIN 45672-2; needs "
                                          "fs >= 630 Hz) or building (1-80 Hz)")
    try:
        check_window(p["snapshot_pre_s"], p["snapshot_post_s"]) if p["snapshot_pre_s"] or p["snapshot_post_s"] else None
    except ValueError as exc:
        raise ParamError(str(exc).split(" ", 1)[0], str(exc).split(": ", 1)[1]) from None
    if not set(x.strip() for x in p["snapshot_on"].split(",")) <= {"alarm", "passage"}:
        raise ParamError("snapshot_on", f"{p['snapshot_on']!r}: expected alarm, passage or alarm,passage")
    for h in p["holidays"]:
        import datetime as dt
        try:
            dt.date.fromisoformat(str(h))
        except ValueError:
            raise ParamError("holidays", f"{h!r}: expected ISO dates, e.g. 2026-12-25") from None
    opts = sensor_options(p["sensors_files"])
    nominal = p["nominal_speed_kmh"] / 3.6 if p["nominal_speed_kmh"] > 0 else math.nan
    return ComparatorSettings(ev, p["warning_fraction"], p["clear_fraction"], p["hold_s"], p["metrics_period_s"],
                              p["onset_kb"], p["onset_ppv_mm_s"] * 1e-3, p["passage_hold_s"], p["campaign"],
                              vehicles=(tuple(p["vehicles"]) or None) if p["estimate_speed"] else (),
                              speed=axle_speed.SpeedSettings(nominal_speed_m_s=nominal),
                              sensor_options=opts, alarm=rule, alarm_overrides=overrides,
                              period_mode="clock" if period == "clock" else "fixed", time_zone=p["time_zone"],
                              holidays=tuple(p["holidays"]), din45672_2=p["din45672_2"],
                              working_range=p["working_range"], interval_s=p["interval_s"],
                              indicative_kb=p["indicative_kb"], indicative_kb_alarms=p["indicative_kb_alarms"])
