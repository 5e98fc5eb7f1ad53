"""recorder node: every /railvib/... topic plus /diagnostics and /rosout → bags/<campaign>/<start>/.

Parameters:
  campaign ("railvib")            bag folder bags/<campaign>/<UTC start time>/
  bags_dir ("")                   default: <repo>/bags
  split_size_mb (512.0), split_duration_s (3600.0)   file splitting
  sync_period_s (0.5)             chunk closed, flushed and fsynced at least this often
  topics (string[], empty = all railvib topics, /diagnostics, /rosout, as they appear)

Messages are written serialized, as they arrive (raw subscriptions; no decode / re-encode).
Per sensor topic the chunk sequence numbers are tracked: gaps are transport losses; the
device's own gaps (FLAG_GAP) are counted too. Both, and anything the recorder had to drop (a
disk error), are on /diagnostics and in the bag (metadata.yaml custom_data and MCAP metadata
``railvib_completeness``). A write error (full disk, file size limit) stops writing, keeps every
closed file valid, and raises an ERROR diagnostic and a VibrationAlarm.
"""
from __future__ import annotations

import datetime
import errno
import pathlib
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from railvib_msgs.msg import VibrationAlarm, VibrationChunk

from railvib import topics
from railvib.io.bag_writer import BagWriter, qos_to_dict
from railvib.node_specs import NODE_PARAMETERS
from nodes import qos
from nodes.ros_util import ERROR, OK, WARN, declare, diagnostic_array, message_class, spin_node, status, to_stamp

PARAMETERS = NODE_PARAMETERS["recorder"]
ROOT = pathlib.Path(__file__).resolve().parents[1]
FLAG_GAP = VibrationChunk.FLAG_GAP


class SensorCompleteness:
    def __init__(self):
        self.first = None
        self.last = None
        self.received = 0
        self.lost = 0            # chunks missing from the sequence (transport)
        self.device_gaps = 0     # chunks flagged FLAG_GAP by the driver
        self.device_gap_samples = 0
        self.duplicates = 0

    def add(self, seq, flags, gap_samples):
        self.received += 1
        if self.first is None:
            self.first = self.last = seq
        elif seq > self.last:
            self.lost += seq - self.last - 1
            self.last = seq
        else:
            self.duplicates += 1
        if flags & FLAG_GAP:
            self.device_gaps += 1
            self.device_gap_samples += gap_samples

    def as_dict(self):
        expected = (self.last - self.first + 1) if self.first is not None else 0
        return {"received": self.received, "expected": expected, "lost_in_transport": self.lost,
                "completeness": (self.received - self.duplicates) / expected if expected else 1.0,
                "device_gaps": self.device_gaps, "device_gap_samples": self.device_gap_samples,
                "first_sequence": self.first, "last_sequence": self.last}


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        self.name_for_errors = f"recorder {self.get_name()}"
        self._declare_topics_param()
        p = declare(self, {k: v for k, v in PARAMETERS.items() if v[0] is not list})
        self.only = [t for t in self.get_parameter("topics").value if t]
        base = pathlib.Path(p["bags_dir"]) if p["bags_dir"] else ROOT / "bags"
        start = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        self.bag_dir = base / p["campaign"] / start
        self.writer = BagWriter(self.bag_dir, split_bytes=int(p["split_size_mb"] * (1 << 20)),
                                split_s=p["split_duration_s"],
                                custom_data={"campaign": p["campaign"], "recorder": "railvib"})
        self.writer.write_metadata()
        self.subs = {}
        self.completeness: dict[str, SensorCompleteness] = {}
        self.dropped = 0
        self.failed = None
        self.received = 0
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.pub_alarm = self.create_publisher(VibrationAlarm, topics.ALARMS, qos.ALARMS)
        self.create_timer(p["sync_period_s"], self.sync)
        self.create_timer(1.0, self.discover)
        self.create_timer(1.0, self.publish_diagnostics)
        self.discover()
        self.get_logger().info(f"recording to {self.bag_dir}")

    def _declare_topics_param(self):
        from rcl_interfaces.msg import ParameterDescriptor, ParameterType
        self.declare_parameter("topics", [""], ParameterDescriptor(type=ParameterType.PARAMETER_STRING_ARRAY))

    def wanted(self, name: str) -> bool:
        if self.only:
            return name in self.only
        return name.startswith("/railvib/") or name in (topics.DIAGNOSTICS, topics.ROSOUT)

    def discover(self):
        for name, types in self.get_topic_names_and_types():
            if name in self.subs or not self.wanted(name) or len(types) != 1:
                continue
            type_name = types[0]
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            offered = infos[0].qos_profile
            type_hash = str(getattr(infos[0], "topic_type_hash", "") or "")
            sub_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(1000, offered.depth),
                                 reliability=offered.reliability,
                                 durability=(DurabilityPolicy.TRANSIENT_LOCAL
                                             if offered.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                             else DurabilityPolicy.VOLATILE))
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warn(f"{name}: unknown type {type_name}, not recorded")
                self.subs[name] = None
                continue
            self.writer.add_topic(name, type_name, [qos_to_dict(i.qos_profile) for i in infos],
                                  _hash_text(type_hash))
            is_sensor = name.startswith(topics.SENSOR_PREFIX)
            self.subs[name] = self.create_subscription(
                cls, name, lambda data, n=name, s=is_sensor: self.on_message(n, data, s), sub_qos, raw=True)
            self.get_logger().info(f"recording {name} ({type_name})")

    def on_message(self, topic, data: bytes, is_sensor: bool):
        now_ns = self.get_clock().now().nanoseconds
        self.received += 1
        if is_sensor:
            try:
                m = deserialize_message(data, VibrationChunk)
                self.completeness.setdefault(topic, SensorCompleteness()).add(m.sequence, m.flags, m.gap_samples)
            except Exception as exc:  # a chunk that does not decode is still recorded as it is
                self.get_logger().warn(f"{topic}: chunk does not decode ({exc})")
        if self.failed:
            self.dropped += 1
            return
        try:
            self.writer.write(topic, bytes(data), now_ns)
        except OSError as exc:
            self.fail(exc)
            self.dropped += 1

    def sync(self):
        if self.failed:
            return
        self.writer.completeness = {t: c.as_dict() for t, c in self.completeness.items()}
        self.writer.completeness["_recorder"] = {"dropped_by_recorder": self.dropped}
        try:
            self.writer.sync()
        except OSError as exc:
            self.fail(exc)

    def fail(self, exc: OSError):
        self.failed = f"{errno.errorcode.get(exc.errno, exc.errno)}: {exc.strerror or exc}"
        self.get_logger().error(f"recording stopped: {self.failed}; files closed before stay valid")
        a = VibrationAlarm()
        t = time.time()
        a.header.stamp = to_stamp(t)
        a.header.frame_id = "recorder"
        a.severity, a.source = VibrationAlarm.SEVERITY_ALARM, VibrationAlarm.SOURCE_MEASURED
        a.standard, a.clause, a.quantity = "railvib recorder", "recording", "disk"
        a.text = f"ALARM recorder: writing {self.bag_dir} failed ({self.failed}); recording stopped"
        self.pub_alarm.publish(a)
        self.publish_diagnostics()

    def publish_diagnostics(self):
        sts = []
        for t, c in self.completeness.items():
            d = c.as_dict()
            level = WARN if d["lost_in_transport"] or d["device_gaps"] else OK
            sts.append(status(f"railvib recorder: {t}", level,
                              f"completeness {d['completeness'] * 100:.3f} %", hardware_id=t,
                              **{k: v for k, v in d.items() if v is not None}))
        size = sum((self.bag_dir / f.path).stat().st_size for f in self.writer.files
                   if (self.bag_dir / f.path).exists())
        level, msg = (ERROR, f"recording stopped: {self.failed}") if self.failed else (OK, "recording")
        sts.append(status("railvib recorder", level, msg, hardware_id=str(self.bag_dir),
                          topics=len([s for s in self.subs.values() if s is not None]),
                          messages=self.received, dropped_by_recorder=self.dropped, bytes=size,
                          files=len(self.writer.files)))
        self.pub_diag.publish(diagnostic_array(self, sts))

    def close(self):
        if not self.failed:
            self.writer.completeness = {t: c.as_dict() for t, c in self.completeness.items()}
            self.writer.completeness["_recorder"] = {"dropped_by_recorder": self.dropped}
            try:
                self.writer.close()
            except OSError as exc:
                self.get_logger().error(f"closing the bag failed: {exc}")
        self.get_logger().info(f"bag closed: {self.bag_dir} ({self.received} messages)")


def _hash_text(h) -> str:
    """rclpy gives a TypeHash object; rosbag2 stores 'RIHS01_<hex>'."""
    text = str(h)
    if text.startswith("RIHS"):
        return text
    value = getattr(h, "value", None)
    version = getattr(h, "version", 1)
    if value:
        return f"RIHS{version:02d}_" + bytes(value).hex()
    return ""


def main(argv=None) -> int:
    return spin_node(Recorder, argv, name="recorder")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
