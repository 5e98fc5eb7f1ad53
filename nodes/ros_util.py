"""Small rclpy helpers shared by the nodes: message classes, stamps, diagnostics, main loop."""
from __future__ import annotations

import importlib
import math
import signal
import sys
import time
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from railvib import topics
from nodes import qos

OK, WARN, ERROR, STALE = 0, 1, 2, 3  # DiagnosticStatus levels (the message stores them as bytes)


def message_class(type_name: str):
    """The rclpy class of ``pkg/msg/Name``."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def to_stamp(t_s: float) -> Time:
    """builtin_interfaces/Time of a time in seconds (sample clock, epoch or relative)."""
    sec = math.floor(t_s)
    nsec = int(round((t_s - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=int(sec), nanosec=nsec)


def from_stamp(stamp) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


#: the interval fields of a SensorPassageResult without an interval (a message's float default is 0)
NO_INTERVAL = {"interval_confidence": math.nan, "predicted_ppv_low": math.nan, "predicted_ppv_high": math.nan,
               "predicted_kb_fmax_low": math.nan, "predicted_kb_fmax_high": math.nan, "predicted_vdb_low": math.nan,
               "predicted_vdb_high": math.nan, "interval_largest_source": "", "measured_ppv_inside_interval": False}


def alarm_msg(al, sensor_id: str, axis: str, passage_id: str, stamp_s: float):
    """A railvib_msgs/VibrationAlarm (source PREDICTED) of a core PredictedAlarm
    (railvib.prediction.predicted_alarm), stamped ``stamp_s`` [s] on the sample clock."""
    from railvib_msgs.msg import VibrationAlarm
    a = VibrationAlarm()
    a.header.stamp = to_stamp(stamp_s)
    a.header.frame_id = sensor_id
    a.severity = VibrationAlarm.SEVERITY_WARNING if al.severity == "warning" else VibrationAlarm.SEVERITY_ALARM
    a.source = VibrationAlarm.SOURCE_PREDICTED
    a.standard, a.clause = al.standard, al.clause
    a.sensor_id, a.axis, a.quantity = sensor_id, axis, "ppv"
    a.value, a.limit, a.frequency, a.passage_id = al.ppv_m_s, al.limit_m_s, al.frequency_hz, passage_id
    a.level = 1.0  # the guideline value itself
    a.exceeded_at = al.exceeded_at if al.interval_m_s is not None else ""
    a.text = al.text
    return a


def qos_for(topic: str):
    """The QoS railvib uses on ``topic`` (publishers and subscribers alike)."""
    if topic.startswith(topics.SENSOR_PREFIX):
        return qos.SENSOR
    return {
        topics.ALARMS: qos.ALARMS, topics.PASSAGES: qos.PASSAGES, topics.FORCES: qos.FORCES,
        topics.METRICS: qos.METRICS, topics.DIAGNOSTICS: qos.DIAGNOSTICS, topics.CLOCK: qos.CLOCK,
        topics.ASSESSMENT: qos.ASSESSMENT, topics.INTERVALS: qos.INTERVALS,
    }.get(topic, qos.PREVIEW if topic.startswith(topics.PREVIEW_PREFIX) else qos.METRICS)


def status(name: str, level: int, message: str, hardware_id: str = "", **values) -> DiagnosticStatus:
    """One DiagnosticStatus; keyword values become KeyValue pairs (formatted with str)."""
    return DiagnosticStatus(
        level=bytes([level]),  # diagnostic_msgs uses the IDL type byte
        name=name, message=message, hardware_id=hardware_id,
        values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()])


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def diagnostic_array(node, statuses) -> DiagnosticArray:
    """The statuses with the wall-clock stamp, and the publishing node's name as ``header.frame_id``
    (``railvib up`` matches the statuses to its children by it)."""
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    arr.header.frame_id = node.get_name()
    arr.status = list(statuses)
    return arr


def declare(node, spec: dict) -> dict:
    """Declare the parameters of ``spec`` and return their values; ValueError if a required one is unset."""
    values = {}
    for name, (typ, default, _doc) in spec.items():
        node.declare_parameter(name, default if default is not None else typ())
        v = node.get_parameter(name).value
        if default is None and v in ("", None):
            raise ValueError(f"parameter '{name}' is required ({_doc})")
        if typ is float and isinstance(v, int):
            v = float(v)
        if not isinstance(v, typ):
            raise ValueError(f"parameter '{name}': expected {typ.__name__}, got {v!r}")
        values[name] = v
    return values


#: how often a node with device or compute work (``work()``) serves its callbacks [s]
SPIN_PERIOD_S = 0.02


def spin_node(make_node: Callable[[], "rclpy.node.Node"], args=None, name: str = "railvib node") -> int:
    """Run one node until SIGINT/SIGTERM; return the process exit code."""
    from rclpy.signals import SignalHandlerOptions
    # our own SIGINT/SIGTERM handling: the loop ends, close() still logs and flushes, then shutdown
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    stop = {"flag": False}

    def _term(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, _term)
    try:
        node = make_node()
    except ValueError as exc:  # configuration errors (ConfigError too): one line, exit code 2
        print(f"{name}: {exc}", file=sys.stderr)
        if rclpy.ok():
            rclpy.shutdown()
        return 2
    # one executor that keeps the node (rclpy.spin_once(node) adds and removes the node on every
    # call; the alarm latency bench measured no difference, p50 37.3 ms either way)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        work = getattr(node, "work", None)
        spun = 0.0
        while rclpy.ok() and not stop["flag"] and not getattr(node, "done", False):
            if work is None:
                executor.spin_once(timeout_sec=0.1)
            else:  # nodes with device or compute work: run it between callbacks
                # the callbacks (timers, parameters) at most every SPIN_PERIOD_S: one spin_once costs
                # ~0.5 ms, and a device's data arriving meanwhile waits for it
                now = time.monotonic()
                if now - spun >= SPIN_PERIOD_S:
                    executor.spin_once(timeout_sec=0.0)
                    spun = now
                work()
        code = getattr(node, "exit_code", 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close:
                close()
            executor.remove_node(node)
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
