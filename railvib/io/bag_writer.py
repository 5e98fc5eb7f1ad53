"""Writing rosbag2 bag directories with MCAP storage, as ``ros2 bag record`` would.

Layout: ``<bag>/metadata.yaml`` (rosbag2 format version 9) plus ``<bag>/<name>_<i>.mcap``. Each
MCAP file has profile ``ros2``, one ``ros2msg`` schema per type carrying the full dependency text,
``cdr`` channels whose metadata holds ``offered_qos_profiles`` and ``topic_type_hash``, zstd
chunks, and — when closed — the metadata records ``rosbag2`` (the bag's metadata) and
``railvib_completeness``. Messages are written as received (serialized CDR, never re-encoded).

Durability: :meth:`BagWriter.sync` closes the open chunk, flushes and fsyncs the file and rewrites
``metadata.yaml`` atomically; the recorder calls it at least once a second, so a crash loses at
most the last second and ``railvib bag recover`` restores the rest. Files split by size or duration.
"""
from __future__ import annotations

import json
import os
import pathlib
from dataclasses import dataclass, field

import yaml
from mcap.writer import CompressionType, Writer

from railvib.io.msg_schema import message_definition_text

ROSBAG2_VERSION = 9


@dataclass
class TopicInfo:
    name: str
    type: str
    offered_qos: list            # list of QoS dicts (rosbag2 v9 form)
    type_hash: str = ""
    count: int = 0
    channel_ids: dict = field(default_factory=dict)   # file index → channel id


@dataclass
class FileInfo:
    path: str
    start_ns: int = 0
    end_ns: int = 0
    count: int = 0


class BagWriter:
    def __init__(self, bag_dir, split_bytes: int = 512 << 20, split_s: float = 3600.0,
                 chunk_bytes: int = 4 << 20, compression: str = "zstd", custom_data=None):
        self.dir = pathlib.Path(bag_dir)
        self.dir.mkdir(parents=True, exist_ok=False)
        self.split_bytes, self.split_ns = split_bytes, int(split_s * 1e9)
        self.chunk_bytes = chunk_bytes
        self.compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                            "none": CompressionType.NONE}[compression]
        self.topics: dict[str, TopicInfo] = {}
        self.files: list[FileInfo] = []
        self.custom_data = dict(custom_data or {})
        self.completeness: dict = {}
        self._schemas: dict[str, int] = {}
        self._fh = None
        self._writer = None
        self.closed = False
        self._open_file()

    # ------------------------------------------------------------------------------------------
    def _open_file(self):
        idx = len(self.files)
        name = f"{self.dir.name}_{idx}.mcap"
        self._fh = open(self.dir / name, "wb")
        self._writer = Writer(self._fh, chunk_size=self.chunk_bytes, compression=self.compression)
        self._writer.start(profile="ros2", library="railvib")
        self._schemas = {}
        for t in self.topics.values():
            t.channel_ids.pop(idx, None)
        self.files.append(FileInfo(name))

    def _channel(self, t: TopicInfo) -> int:
        idx = len(self.files) - 1
        if idx not in t.channel_ids:
            sid = self._schemas.get(t.type)
            if sid is None:
                pkg, _, name = t.type.split("/")
                sid = self._writer.register_schema(f"{pkg}/msg/{name}", "ros2msg",
                                                   message_definition_text(t.type).encode())
                self._schemas[t.type] = sid
            meta = {"offered_qos_profiles": yaml.safe_dump(t.offered_qos, sort_keys=False).rstrip(),
                    "topic_type_hash": t.type_hash}
            t.channel_ids[idx] = self._writer.register_channel(t.name, "cdr", sid, meta)
        return t.channel_ids[idx]

    def add_topic(self, name: str, type_name: str, offered_qos: list, type_hash: str = "") -> None:
        if name not in self.topics:
            self.topics[name] = TopicInfo(name, type_name, offered_qos, type_hash)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Write one serialized message; OSError (e.g. a full disk) propagates to the caller."""
        t = self.topics[topic]
        f = self.files[-1]
        if f.count and (self._fh.tell() >= self.split_bytes or log_time_ns - f.start_ns >= self.split_ns):
            self._close_file()
            self._open_file()
            f = self.files[-1]
        cid = self._channel(t)
        self._writer.add_message(cid, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns if publish_time_ns is not None else log_time_ns,
                                 sequence=t.count)
        t.count += 1
        if f.count == 0:
            f.start_ns = log_time_ns
        f.start_ns = min(f.start_ns, log_time_ns)
        f.end_ns = max(f.end_ns, log_time_ns)
        f.count += 1

    # ------------------------------------------------------------------------------------------
    def sync(self) -> None:
        """Close the open chunk, flush, fsync, and rewrite metadata.yaml (atomic)."""
        self._writer.flush()
        os.fsync(self._fh.fileno())
        self.write_metadata()

    def _close_file(self):
        self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(self.metadata()["rosbag2_bagfile_information"])})
        self._writer.add_metadata("railvib_completeness", {"json": json.dumps(self.completeness)})
        self._writer.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()

    def close(self) -> None:
        if self.closed:
            return
        self._close_file()
        self.write_metadata()
        self.closed = True

    # ------------------------------------------------------------------------------------------
    def metadata(self) -> dict:
        starts = [f.start_ns for f in self.files if f.count]
        ends = [f.end_ns for f in self.files if f.count]
        start = min(starts) if starts else 0
        custom = {k: str(v) for k, v in self.custom_data.items()}
        custom["railvib_completeness"] = json.dumps(self.completeness)
        return {"rosbag2_bagfile_information": {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(t.count for t in self.topics.values()),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.offered_qos, "type_description_hash": t.type_hash},
                 "message_count": t.count} for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path for f in self.files],
            "files": [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                       "duration": {"nanoseconds": f.end_ns - f.start_ns}, "message_count": f.count}
                      for f in self.files],
            "custom_data": custom,
            "ros_distro": "jazzy",
        }}

    def write_metadata(self) -> None:
        tmp = self.dir / "metadata.yaml.tmp"
        with open(tmp, "w") as fh:
            yaml.safe_dump(self.metadata(), fh, sort_keys=False)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.dir / "metadata.yaml")


def qos_to_dict(qos) -> dict:
    """A rclpy QoSProfile as the rosbag2 v9 metadata dict."""
    def dur(d):
        ns = d.nanoseconds if hasattr(d, "nanoseconds") else 0
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    return {"history": qos.history.name.lower(), "depth": qos.depth,
            "reliability": qos.reliability.name.lower(), "durability": qos.durability.name.lower(),
            "deadline": dur(qos.deadline), "lifespan": dur(qos.lifespan),
            "liveliness": qos.liveliness.name.lower(),
            "liveliness_lease_duration": dur(qos.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions)}


