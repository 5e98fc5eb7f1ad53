"""recorder node: every /railvib/... topic plus /diagnostics and /rosout → bags/<campaign>/<start>/.

Parameters: railvib/node_specs.py (``recorder``).

Messages are written serialized, as they arrive (raw subscriptions; no decode / re-encode).
Log time is the arrival time, except for a message received more than ``late_s`` after it was
published (transient-local history a restarted recorder gets again): its log time is then its
publish time (the DDS source timestamp), so playing by log time keeps the original timing. The
publish time of every message is its DDS source timestamp.

Per sensor topic the stream's continuity (railvib.monitoring.continuity: run_id, sequence, sample
clock) is tracked: transport losses, chunks lost across driver restarts, device gaps, duplicates,
and what the recorder dropped (it could not write). At every sync (``sync_period_s``) this record
goes into metadata.yaml (custom_data ``railvib_completeness``), and into each MCAP file as it is
closed; ``railvib bag info`` recomputes completeness from what the files hold and this record.

Continuing: a recorder started for a campaign whose latest bag was not closed by its recorder
(SIGKILL, a crash) and was written less than ``resume_within_s`` ago continues that bag with a new
file (custom_data ``resumed_count``, ``resumed_at``), and skips chunks whose (sensor, run_id,
sequence) the bag already holds (the tail of its files is read at start).

A write error (full disk, file size limit) stops writing (files synced before stay valid), raises
one VibrationAlarm and an ERROR diagnostic "not recording: ..."; every message received meanwhile
is counted as dropped, and the recorder tries again every ``retry_period_s`` (a new file of the
same bag). A start on a full disk leaves no empty bag folder and keeps retrying the same way.
"""
from __future__ import annotations

import datetime
import errno
import json
import pathlib
import sys
import time

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from railvib_msgs.msg import VibrationAlarm, VibrationChunk

from railvib import topics
from railvib.io.bag_writer import BagWriter, qos_to_dict
from railvib.io.bags import BagError, recover, resume_state
from railvib.monitoring.continuity import StreamContinuity
from railvib.node_specs import NODE_PARAMETERS
from nodes import qos
from nodes.ros_util import ERROR, OK, WARN, declare, diagnostic_array, message_class, spin_node, status, to_stamp

PARAMETERS = NODE_PARAMETERS["recorder"]
ROOT = pathlib.Path(__file__).resolve().parents[1]


def _utc(t=None) -> str:
    return datetime.datetime.fromtimestamp(time.time() if t is None else t,
                                           datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def resumable_bag(campaign_dir: pathlib.Path, campaign: str, within_s: float):
    """The campaign's latest bag if an earlier railvib recorder of the campaign wrote it less than
    ``within_s`` ago and did not close it; else None."""
    if within_s <= 0 or not campaign_dir.is_dir():
        return None
    bags = sorted(p for p in campaign_dir.iterdir() if (p / "metadata.yaml").is_file())
    if not bags:
        return None
    bag = bags[-1]
    md = bag / "metadata.yaml"
    try:
        custom = yaml.safe_load(md.read_text())["rosbag2_bagfile_information"].get("custom_data") or {}
    except (yaml.YAMLError, KeyError, TypeError, OSError):
        return None
    if (custom.get("recorder") != "railvib" or custom.get("campaign") != campaign or custom.get("closed") == "true"
            or time.time() - md.stat().st_mtime > within_s):
        return None
    return bag


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        self.name_for_errors = f"recorder {self.get_name()}"
        self._declare_topics_param()
        p = declare(self, {k: v for k, v in PARAMETERS.items() if v[0] is not list})
        self.p = p
        self.only = [t for t in self.get_parameter("topics").value if t]
        base = (pathlib.Path(p["bags_dir"]) if p["bags_dir"] else ROOT / "bags") / p["campaign"]
        self.late_ns = int(p["late_s"] * 1e9)
        self.subs = {}
        self.continuity: dict[str, StreamContinuity] = {}
        self.dropped = 0                 # messages received and not written (this bag, every recorder run)
        self.dropped_by_topic: dict[str, int] = {}
        self.skipped_duplicates = 0      # chunks the bag held already (history received again)
        self.failed = None               # why it is not recording (None: recording)
        self.alarmed = False
        self.received = 0
        self.writer: BagWriter | None = None
        self.resume_from = resumable_bag(base, p["campaign"], p["resume_within_s"])
        self.bag_dir = self.resume_from or base / datetime.datetime.now(datetime.timezone.utc).strftime(
            "%Y%m%dT%H%M%SZ")
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.pub_alarm = self.create_publisher(VibrationAlarm, topics.ALARMS, qos.ALARMS)
        self._open()
        self.create_timer(p["sync_period_s"], self.sync)
        self.create_timer(p["retry_period_s"], self.retry)
        self.create_timer(1.0, self.discover)
        self.create_timer(1.0, self.publish_diagnostics)
        self.discover()

    def _declare_topics_param(self):
        from rcl_interfaces.msg import ParameterDescriptor, ParameterType
        self.declare_parameter("topics", [""], ParameterDescriptor(type=ParameterType.PARAMETER_STRING_ARRAY))

    # ------------------------------------------------------------------------------------------ the bag
    def _writer_args(self):
        p = self.p
        return dict(split_bytes=int(p["split_size_mb"] * (1 << 20)), split_s=p["split_duration_s"])

    def _open(self) -> bool:
        """Open (or continue) the bag; False (and the alarm, once) if the disk refuses."""
        w = None
        try:
            if self.resume_from is not None:
                w = self._resume(self.resume_from)
            else:
                w = BagWriter(self.bag_dir, custom_data={"campaign": self.p["campaign"], "recorder": "railvib",
                                                         "closed": "false"}, **self._writer_args())
            w.completeness = self.record()
            w.write_metadata()
        except BagError as exc:   # an earlier bag we cannot read: a new bag instead
            self.get_logger().warn(f"cannot continue {self.resume_from} ({exc}); starting a new bag")
            self.resume_from = None
            self.bag_dir = self.bag_dir.parent / datetime.datetime.now(datetime.timezone.utc).strftime(
                "%Y%m%dT%H%M%SZ")
            return self._open()
        except OSError as exc:
            if w is not None:
                w.discard()
            self.fail(exc)
            return False
        self.writer = w
        self.failed = None
        self.alarmed = False
        self.get_logger().info(("continuing " if self.resume_from else "recording to ") + str(self.bag_dir))
        return True

    def _repair(self, bag: pathlib.Path, why: str) -> dict | None:
        """Rewrite the bag's cut MCAP files from their complete records (railvib.io.bags.recover: the
        originals kept as ``.mcap.damaged``), so that every reader (rosbags, mcap) opens the bag with
        no manual step; the report, or None when it could not (the bag then stays as it is)."""
        try:
            rep = recover(bag, by="railvib recorder")
        except BagError as exc:
            self.get_logger().warn(f"{bag}: the cut files left {why} could not be rewritten ({exc}); "
                                   "`railvib bag recover` can be run later")
            return None
        if not rep["healthy"]:
            cut = {k: v for k, v in rep["files"].items() if v["damage"]}
            self.get_logger().info(f"{bag}: rewrote the files cut {why} from their complete records "
                                   f"({', '.join(k + ': ' + str(v['messages']) + ' messages' for k, v in cut.items())}; "
                                   "the originals kept as .mcap.damaged)")
        return rep

    def _resume(self, bag: pathlib.Path) -> BagWriter:
        st = resume_state(bag)
        cut = sorted(set(p.split(":")[0] for p in st["damaged"]))
        if cut and self._repair(bag, "by the recorder run that stopped") is not None:
            st = resume_state(bag)
        for rec in st["records"]:   # what earlier recorder runs wrote (held), dropped, and counted
            for topic, v in rec.items():
                if topic == "_recorder" and isinstance(v, dict):
                    self.dropped = max(self.dropped, int(v.get("dropped_by_recorder", 0)))
                    for t, n in (v.get("dropped_by_topic") or {}).items():
                        self.dropped_by_topic[t] = max(self.dropped_by_topic.get(t, 0), int(n))
                elif isinstance(v, dict) and v.get("state") is not None:
                    self.continuity.setdefault(topic, StreamContinuity()).merge(v["state"], held_as="held")
        for topic, keys in st["tail"].items():
            c = self.continuity.setdefault(topic, StreamContinuity())
            for k in keys:
                if not c.holds(k[0], k[1]):
                    c.add(*k)
        custom = dict(st["custom_data"])
        custom.pop("railvib_completeness", None)
        stamps = json.loads(custom.get("resumed_at", "[]") or "[]")
        stamps.append(_utc())
        custom.update({"resumed_count": str(len(stamps)), "resumed_at": json.dumps(stamps), "closed": "false"})
        if cut:
            custom["cut_files"] = json.dumps(cut)
        return BagWriter(bag, files=st["files"], topics=st["topics"], custom_data=custom, **self._writer_args())

    def record(self) -> dict:
        """The completeness record stored in the bag at every sync."""
        out = {t: {**c.summary(), "state": c.state()} for t, c in self.continuity.items()}
        out["_recorder"] = {"dropped_by_recorder": self.dropped, "dropped_by_topic": dict(self.dropped_by_topic),
                            "skipped_duplicates": self.skipped_duplicates}
        return out

    # ------------------------------------------------------------------------------------------ topics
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
            self.topic_args = getattr(self, "topic_args", {})
            self.topic_args[name] = (type_name, [qos_to_dict(i.qos_profile) for i in infos], _hash_text(type_hash))
            if self.writer is not None:
                self.writer.add_topic(name, *self.topic_args[name])
            is_sensor = name.startswith(topics.SENSOR_PREFIX)
            self.subs[name] = self.create_subscription(
                cls, name, lambda data, info, n=name, s=is_sensor: self.on_message(n, data, info, s), sub_qos,
                raw=True)
            self.get_logger().info(f"recording {name} ({type_name})")

    def on_message(self, topic, data: bytes, info, is_sensor: bool):
        now_ns = self.get_clock().now().nanoseconds
        src_ns = int(info.get("source_timestamp", 0) or 0) if isinstance(info, dict) else 0
        log_ns = src_ns if src_ns and now_ns - src_ns > self.late_ns else now_ns
        self.received += 1
        key, chunk = (topic, None, None), None
        if is_sensor:
            try:
                m = deserialize_message(data, VibrationChunk)
                chunk = (m.run_id, m.sequence, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                         m.samples_per_axis, m.sample_rate, m.flags, m.gap_samples)
                key = (topic, m.run_id, m.sequence)
            except Exception as exc:  # a chunk that does not decode is still recorded as it is
                self.get_logger().warn(f"{topic}: chunk does not decode ({exc})")
        cont = self.continuity.setdefault(topic, StreamContinuity()) if chunk else None
        if cont is not None and cont.holds(chunk[0], chunk[1]):
            cont.add(*chunk)            # counted as a duplicate; the bag has it already
            self.skipped_duplicates += 1
            return
        w = self.writer
        if w is None or w.failed is not None:
            self._dropped(topic, cont, chunk)
            return
        if topic not in w.topics and topic in getattr(self, "topic_args", {}):
            w.add_topic(topic, *self.topic_args[topic])
        try:
            w.write(topic, bytes(data), log_ns, src_ns or log_ns, key=key)
        except OSError as exc:
            self._dropped(topic, cont, chunk)
            self.fail(exc)
            return
        if cont is not None:
            cont.add(*chunk)

    def _dropped(self, topic, cont, chunk):
        self.dropped += 1
        self.dropped_by_topic[topic] = self.dropped_by_topic.get(topic, 0) + 1
        if cont is not None:
            cont.add(*chunk, stored=False)

    # ------------------------------------------------------------------------------------------ disk
    def sync(self):
        w = self.writer
        if w is None:
            return
        w.completeness = self.record()
        try:
            w.sync()
        except OSError as exc:
            self.fail(exc)

    def retry(self):
        """Not recording: try again (the bag, or a new file of it)."""
        if self.writer is None:
            self._open()
            return
        if self.writer.failed is None:
            return
        try:
            self.writer.reopen()
        except OSError as exc:
            self.failed = _why(exc)
            return
        self.failed = None
        self.alarmed = False
        self.get_logger().info(f"recording again to {self.bag_dir} ({self.writer.files[-1].path})")

    def fail(self, exc: OSError):
        """Writing failed: what was pending is dropped; one alarm per failure."""
        w = self.writer
        if w is not None and w.lost_keys:
            for topic, run_id, seq in w.lost_keys:
                self.dropped += 1
                self.dropped_by_topic[topic] = self.dropped_by_topic.get(topic, 0) + 1
                if run_id is not None and topic in self.continuity:
                    self.continuity[topic].unstore([(run_id, seq)])
            w.lost_keys = []
            w.completeness = self.record()
            try:
                w.write_metadata()
            except OSError:
                pass
        self.failed = _why(exc)
        if self.alarmed:
            return
        self.alarmed = True
        self.get_logger().error(f"not recording: {self.failed}; files synced before stay valid; "
                                f"retrying every {self.p['retry_period_s']:g} s")
        a = VibrationAlarm()
        a.header.stamp = to_stamp(time.time())
        a.header.frame_id = "recorder"
        a.severity, a.source = VibrationAlarm.SEVERITY_ALARM, VibrationAlarm.SOURCE_MEASURED
        a.standard, a.clause, a.quantity = "railvib recorder", "recording", "disk"
        a.text = f"ALARM recorder: writing {self.bag_dir} failed ({self.failed}); not recording"
        self.pub_alarm.publish(a)
        self.publish_diagnostics()

    def publish_diagnostics(self):
        sts = []
        for t, c in self.continuity.items():
            d = c.summary()
            level = WARN if (d["lost_in_transport"] or d["device_gaps"] or d["lost_across_restarts"]
                             or d["dropped_by_recorder"]) else OK
            sts.append(status(f"railvib recorder: {t}", level,
                              f"completeness {d['completeness'] * 100:.3f} %", hardware_id=t,
                              **{k: v for k, v in d.items() if v is not None}))
        w = self.writer
        files = w.files if w is not None else []
        size = sum((self.bag_dir / f.path).stat().st_size for f in files if (self.bag_dir / f.path).exists())
        if self.failed:
            level, msg = ERROR, (f"not recording: {self.failed}; {self.dropped} messages dropped; retrying every "
                                 f"{self.p['retry_period_s']:g} s")
        else:
            level, msg = OK, "recording"
        sts.append(status("railvib recorder", level, msg, hardware_id=str(self.bag_dir),
                          topics=len([s for s in self.subs.values() if s is not None]),
                          messages=self.received, dropped_by_recorder=self.dropped,
                          skipped_duplicates=self.skipped_duplicates, bytes=size, files=len(files),
                          resumed=self.resume_from is not None))
        self.pub_diag.publish(diagnostic_array(self, sts))

    def close(self):
        w = self.writer
        if w is not None:
            w.completeness = self.record()
            w.custom_data["closed"] = "true"
            try:
                w.close()
            except OSError as exc:
                self.get_logger().error(f"closing the bag failed: {exc}")
            else:   # a file cut by a full disk while recording, the disk writable again: rewritten, so that
                    # every reader opens the bag (not while the disk still refuses: a rewrite needs room)
                try:
                    if self.failed is None and resume_state(self.bag_dir, tail_chunks=0)["damaged"]:
                        self._repair(self.bag_dir, "by the full disk")
                except (BagError, OSError) as exc:
                    self.get_logger().warn(f"{self.bag_dir}: could not check its files ({exc})")
        self.get_logger().info(f"bag closed: {self.bag_dir} ({self.received} messages, {self.dropped} dropped)")


def _why(exc: OSError) -> str:
    return f"{errno.errorcode.get(exc.errno, exc.errno)}: {exc.strerror or exc}"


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
