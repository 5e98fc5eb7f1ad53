"""Writing rosbag2 bag directories with MCAP storage, as ``ros2 bag record`` would.

Layout: ``<bag>/metadata.yaml`` (rosbag2 format version 9) plus ``<bag>/<name>_<i>.mcap``. Each
MCAP file has profile ``ros2``, one ``ros2msg`` schema per type carrying the full dependency text,
``cdr`` channels whose metadata holds ``offered_qos_profiles`` and ``topic_type_hash``, zstd
chunks, and — when closed — the metadata records ``rosbag2`` (the bag's metadata) and
``railvib_completeness``. Messages are written as received (serialized CDR, never re-encoded).

Durability: :meth:`BagWriter.sync` closes the open chunk, flushes and fsyncs the file and rewrites
``metadata.yaml`` atomically; the recorder calls it at least once a second, so a crash loses at
most the last second and ``railvib bag recover`` restores the rest. Files split by size or duration.

Failures: a write, flush or fsync that fails (a full disk) abandons the open file (what reached
the disk before the last sync stays readable; the messages since are taken off the counts, and a
file left without any is removed); :meth:`BagWriter.reopen` starts a new file of the same bag. A
reserve file (``.railvib_reserve``, :data:`RESERVE_BYTES`) is given up at the first failure so that
``metadata.yaml`` can still be rewritten with what was dropped.

Resuming: ``BagWriter(dir, files=[...], topics={...})`` continues an existing bag directory with a
new file (the next free ``<dir>_<i>.mcap``); ``metadata.yaml`` then lists every file.
"""
from __future__ import annotations

import errno
import json
import os
import pathlib
import shutil
from dataclasses import dataclass, field

import yaml
from mcap.writer import CompressionType, Writer

from railvib.io.msg_schema import message_definition_text

ROSBAG2_VERSION = 9
RESERVE_BYTES = 256 << 10      # space held back for metadata.yaml after a failure [B]
RESERVE_NAME = ".railvib_reserve"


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
                 chunk_bytes: int = 4 << 20, compression: str = "zstd", custom_data=None,
                 files=None, topics=None, open_file: bool = True):
        """A new bag directory (must not exist), or with ``files``/``topics`` an existing one
        continued. OSError (e.g. a full disk) propagates; a new directory is then removed again."""
        self.dir = pathlib.Path(bag_dir)
        self._created = files is None
        self.dir.mkdir(parents=True, exist_ok=not self._created)
        self.split_bytes, self.split_ns = split_bytes, int(split_s * 1e9)
        self.chunk_bytes = chunk_bytes
        self.compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                            "none": CompressionType.NONE}[compression]
        self.topics: dict[str, TopicInfo] = dict(topics or {})
        self.files: list[FileInfo] = list(files or [])
        self.custom_data = dict(custom_data or {})
        self.completeness: dict = {}
        self._schemas: dict[str, int] = {}
        self._fh = None
        self._writer = None
        self._pending: dict[str, int] = {}   # messages per topic since the last successful sync
        self._pending_keys: list = []
        self.lost_keys: list = []            # keys of messages lost in a failure (the caller clears it)
        self.failed: OSError | None = None
        self.closed = False
        if open_file:
            try:
                self._open_file()
                self._reserve()
            except OSError:
                self.discard()
                raise

    def _reserve(self):
        """Hold back RESERVE_BYTES (given up on a failure, for metadata.yaml)."""
        path = self.dir / RESERVE_NAME
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
            try:
                os.posix_fallocate(fd, 0, RESERVE_BYTES)
            finally:
                os.close(fd)
        except OSError:
            path.unlink(missing_ok=True)

    def _release_reserve(self):
        (self.dir / RESERVE_NAME).unlink(missing_ok=True)

    def discard(self):
        """Remove what a new bag created (a start that failed): no empty bag folders left behind."""
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError:
                pass
            self._fh = None
        self._release_reserve()
        if self._created:
            for f in self.files:
                (self.dir / f.path).unlink(missing_ok=True)
            for name in ("metadata.yaml", "metadata.yaml.tmp"):
                (self.dir / name).unlink(missing_ok=True)
            try:
                self.dir.rmdir()
            except OSError:
                pass

    # ------------------------------------------------------------------------------------------
    def _open_file(self):
        idx = len(self.files)
        while (self.dir / f"{self.dir.name}_{idx}.mcap").exists():
            idx += 1
        name = f"{self.dir.name}_{idx}.mcap"
        self._fh = open(self.dir / name, "wb")
        self._writer = Writer(self._fh, chunk_size=self.chunk_bytes, compression=self.compression)
        self._writer.start(profile="ros2", library="railvib")
        self._schemas = {}
        for t in self.topics.values():
            t.channel_ids.pop(len(self.files), None)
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

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              key=None) -> None:
        """Write one serialized message; OSError (e.g. a full disk) abandons the open file and
        propagates to the caller. ``key`` (any value) is listed in :attr:`lost_keys` if the message
        never reaches the disk."""
        if self.failed is not None:
            raise self.failed
        t = self.topics[topic]
        f = self.files[-1]
        try:
            if f.count and (self._fh.tell() >= self.split_bytes or log_time_ns - f.start_ns >= self.split_ns):
                self._close_file()
                self._durable()
                self._open_file()
                f = self.files[-1]
            cid = self._channel(t)
            self._writer.add_message(cid, log_time=log_time_ns, data=data,
                                     publish_time=publish_time_ns if publish_time_ns is not None else log_time_ns,
                                     sequence=t.count)
        except OSError as exc:
            self._abandon(exc)
            raise
        t.count += 1
        self._pending[topic] = self._pending.get(topic, 0) + 1
        if key is not None:
            self._pending_keys.append(key)
        if f.count == 0:
            f.start_ns = log_time_ns
        f.start_ns = min(f.start_ns, log_time_ns)
        f.end_ns = max(f.end_ns, log_time_ns)
        f.count += 1

    # ------------------------------------------------------------------------------------------
    def sync(self) -> None:
        """Close the open chunk, flush, fsync, and rewrite metadata.yaml (atomic). A failure
        abandons the open file and raises; after one, only metadata.yaml is rewritten (with the
        drop counts, in the space of the reserve)."""
        new_failure = None
        if self.failed is None:
            try:
                self._writer.flush()
                self._fh.flush()
                os.fsync(self._fh.fileno())
                self._durable()
            except OSError as exc:
                self._abandon(exc)
                new_failure = exc
        try:
            self.write_metadata()
        except OSError as exc:
            if self.failed is not None:
                raise
            self._abandon(exc)            # gives up the reserve: try once more
            new_failure = exc
            self.write_metadata()
        if new_failure is not None:
            raise new_failure

    def _durable(self):
        self._pending, self._pending_keys = {}, []

    def _abandon(self, exc: OSError):
        """The open file cannot be written: keep what reached the disk before the last sync, take
        the messages since off the counts, remove the file if none is left."""
        self.failed = exc
        try:
            self._fh.close()
        except OSError:
            pass
        f = self.files[-1]
        for topic, n in self._pending.items():
            self.topics[topic].count -= n
            f.count -= n
        self.lost_keys += self._pending_keys
        self._pending, self._pending_keys = {}, []
        if f.count <= 0:
            (self.dir / f.path).unlink(missing_ok=True)
            self.files.pop()
        self._release_reserve()

    def reopen(self) -> None:
        """After a failure: start a new file of the same bag (OSError if that fails too, or if
        less than 4 × RESERVE_BYTES are free: the metadata.yaml of the drops comes first)."""
        if self.failed is None:
            return
        free = shutil.disk_usage(self.dir).free
        if free < 4 * RESERVE_BYTES:
            raise OSError(errno.ENOSPC, f"{free} bytes free, {4 * RESERVE_BYTES} needed to record again")
        self._open_file()
        try:
            self._writer.flush()
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as exc:
            self.failed = None
            self._abandon(exc)
            raise
        self.failed = None
        self._reserve()

    def _close_file(self):
        self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(self.metadata()["rosbag2_bagfile_information"])})
        self._writer.add_metadata("railvib_completeness", {"json": json.dumps(self.completeness)})
        self._writer.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()

    def close(self) -> None:
        """Finish the open file (with its summary and metadata records) and metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        if self.failed is None:
            try:
                self._close_file()
            except OSError as exc:
                self._abandon(exc)
        self._release_reserve()
        self.write_metadata()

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
        try:
            with open(tmp, "w") as fh:
                yaml.safe_dump(self.metadata(), fh, sort_keys=False)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.dir / "metadata.yaml")
        except OSError:
            tmp.unlink(missing_ok=True)
            raise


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


