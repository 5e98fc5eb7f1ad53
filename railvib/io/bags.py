"""Reading rosbag2 bags (MCAP or sqlite3) for ``railvib bag``, ``railvib play`` and ``railvib analyze``.

- MCAP files are read with the ``mcap`` reader; where a file is truncated (a crash, a power cut)
  its records are read in order up to the damage and what follows is reported, never guessed.
- sqlite3 bags (and any bag rosbags can open) are read with ``rosbags``.
- A bag without ``metadata.yaml`` is read from its ``.mcap`` files alone (MCAP describes itself).
- Messages are decoded with a rosbags typestore built from the schema text stored in the bag, so
  nothing depends on the types installed on this machine.

:func:`recover` rewrites each damaged MCAP file from its complete chunks (the damaged original is
kept as ``<name>.mcap.damaged``) and rewrites ``metadata.yaml``.
"""
from __future__ import annotations

import json
import pathlib
import sys
from dataclasses import dataclass, field
from typing import Iterator

import yaml

from railvib.io.bag_writer import BagWriter


class BagError(ValueError):
    """A bag that cannot be read (nothing readable), with what is wrong."""


@dataclass
class TopicSummary:
    name: str
    type: str
    count: int = 0
    schema: str = ""     # ros2msg text (MCAP) or msgdef (rosbags)
    offered_qos: list = field(default_factory=list)
    type_hash: str = ""


@dataclass
class BagInfo:
    path: str
    storage: str
    files: list
    topics: dict
    start_ns: int
    end_ns: int
    size_bytes: int
    completeness: dict
    problems: list
    metadata_present: bool
    custom_data: dict = field(default_factory=dict)   # metadata.yaml custom_data (campaign, ...)

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())


def _metadata(bag: pathlib.Path):
    p = bag / "metadata.yaml"
    if not p.is_file():
        return None, f"{p}: missing; reading the .mcap files directly"
    try:
        data = yaml.safe_load(p.read_text())
        return data["rosbag2_bagfile_information"], None
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        return None, f"{p}: unreadable ({exc}); reading the .mcap files directly"


def _mcap_files(bag: pathlib.Path, meta) -> list[pathlib.Path]:
    """The bag's MCAP files in order; a whole-file compressed ``.mcap.zstd`` as its decompressed copy."""
    if meta and meta.get("relative_file_paths"):
        files = [bag / pathlib.PurePath(f).name for f in meta["relative_file_paths"]]
        extra = sorted(set(bag.glob("*.mcap")) - set(files))
        files = [f for f in files if f.exists()] + extra
    else:
        files = sorted(bag.glob("*.mcap")) + sorted(bag.glob("*.mcap.zstd"))
    return [_decompressed(f) if f.name.endswith(".zstd") else f for f in files]


_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
_DECOMPRESSED: dict = {}


def _decompressed(path: pathlib.Path) -> pathlib.Path:
    """A zstd-compressed file (rosbag2's file compression) decompressed once per process into a
    temporary folder (removed at exit), under its name without ``.zstd``."""
    import atexit
    import shutil
    import tempfile
    import zstandard
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _DECOMPRESSED:
        tmp = pathlib.Path(tempfile.mkdtemp(prefix="railvib-zstd-"))
        atexit.register(shutil.rmtree, tmp, True)
        out = tmp / path.name[: -len(".zstd")]
        try:
            with open(path, "rb") as src, open(out, "wb") as dst:
                shutil.copyfileobj(zstandard.ZstdDecompressor().stream_reader(src, read_across_frames=True), dst)
        except zstandard.ZstdError as exc:  # keep what decompressed: scan_mcap reports where it ends
            print(f"railvib: {path}: zstd data damaged after {out.stat().st_size} bytes ({exc})", file=sys.stderr)
        _DECOMPRESSED[key] = out
    return _DECOMPRESSED[key]


def _message_data(data: bytes) -> bytes | None:
    """A message's CDR bytes; rosbag2's per-message zstd compression undone (CDR never starts with
    the zstd magic: its first byte is 0). None if the compressed data is damaged."""
    data = bytes(data)
    if data[:4] == _ZSTD_MAGIC:
        import zstandard
        obj = zstandard.ZstdDecompressor().decompressobj()
        try:
            out = obj.decompress(data)
        except zstandard.ZstdError:
            return None
        return out if obj.eof else None  # a cut frame decompresses partly, without an error
    return data


def _damaged_message(f, topic, t_ns):
    print(f"railvib: {f}: message on {topic} at {t_ns} ns: zstd data damaged; skipped", file=sys.stderr)


def scan_mcap(path: pathlib.Path, want_messages: bool = True):
    """Read one MCAP file in order. Yields ('schema', rec) / ('channel', rec) / ('message', (ch, msg))
    / ('metadata', rec) and finally ('end', error or None)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    with open(path, "rb") as fh:
        reader = StreamReader(fh, skip_magic=False, emit_chunks=False)
        channels = {}
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    yield "schema", rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                    yield "channel", rec
                elif isinstance(rec, Message):
                    if want_messages:
                        yield "message", (channels.get(rec.channel_id), rec)
                elif isinstance(rec, Metadata):
                    yield "metadata", rec
                elif isinstance(rec, Chunk):
                    pass
            yield "end", None
        except (McapError, EOFError, ValueError, OSError, Exception) as exc:  # truncated / corrupt tail
            yield "end", f"{path.name}: damaged after offset {fh.tell()} ({type(exc).__name__}: {exc})"


def bag_info(path) -> BagInfo:
    bag = pathlib.Path(path)
    if not bag.is_dir():
        raise BagError(f"{bag}: not a bag directory")
    meta, problem = _metadata(bag)
    problems = [problem] if problem else []
    storage = (meta or {}).get("storage_identifier") or ("mcap" if list(bag.glob("*.mcap")) else
                                                         "sqlite3" if list(bag.glob("*.db3")) else "")
    if storage == "sqlite3":
        return _rosbags_info(bag, meta, problems)
    files = _mcap_files(bag, meta)
    if not files:
        raise BagError(f"{bag}: no .mcap or .db3 files")
    topics: dict[str, TopicSummary] = {}
    schemas = {}
    start, end = None, None
    completeness = {}
    for f in files:
        summary = _summary(f)
        if summary is not None:  # an intact file: its index says everything
            s_, chans, stats, meta_recs = summary
            for ch in chans.values():
                sch = s_.get(ch.schema_id)
                t = topics.get(ch.topic)
                if t is None:
                    qos = ch.metadata.get("offered_qos_profiles", "")
                    t = topics[ch.topic] = TopicSummary(
                        ch.topic, _type_name(sch.name) if sch else "?", 0, sch.data.decode() if sch else "",
                        yaml.safe_load(qos) if qos else [], ch.metadata.get("topic_type_hash", ""))
                    if sch is None:
                        problems.append(f"{f.name}: topic {ch.topic} has no schema; its messages cannot be decoded")
                t.count += stats.channel_message_counts.get(ch.id, 0)
            if stats.message_count:
                start = stats.message_start_time if start is None else min(start, stats.message_start_time)
                end = stats.message_end_time if end is None else max(end, stats.message_end_time)
            for rec in meta_recs:
                if rec.name == "railvib_completeness":
                    completeness = json.loads(rec.metadata.get("json", "{}"))
            continue
        for kind, rec in scan_mcap(f):
            if kind == "schema":
                schemas[rec.id] = rec
            elif kind == "channel":
                sch = schemas.get(rec.schema_id)
                if rec.topic not in topics:
                    qos = rec.metadata.get("offered_qos_profiles", "")
                    topics[rec.topic] = TopicSummary(
                        rec.topic, _type_name(sch.name) if sch else "?", 0,
                        sch.data.decode() if sch else "", yaml.safe_load(qos) if qos else [],
                        rec.metadata.get("topic_type_hash", ""))
                    if sch is None:
                        problems.append(f"{f.name}: topic {rec.topic} has no schema; its messages cannot be decoded")
            elif kind == "message":
                ch, m = rec
                if ch is None:
                    continue
                topics[ch.topic].count += 1
                start = m.log_time if start is None else min(start, m.log_time)
                end = m.log_time if end is None else max(end, m.log_time)
            elif kind == "metadata" and rec.name == "railvib_completeness":
                completeness = json.loads(rec.metadata.get("json", "{}"))
            elif kind == "end" and rec:
                problems.append(rec + "; run: railvib bag recover " + str(bag))
    if meta and not completeness:
        completeness = json.loads((meta.get("custom_data") or {}).get("railvib_completeness", "{}"))
    if meta:
        for t in meta.get("topics_with_message_count", []):
            name = t["topic_metadata"]["name"]
            if name in topics and t["message_count"] != topics[name].count:
                problems.append(f"metadata.yaml counts {t['message_count']} messages on {name}, "
                                f"the files hold {topics[name].count}")
    size = sum(f.stat().st_size for f in files)
    return BagInfo(str(bag), "mcap", [f.name for f in files], topics, start or 0, end or 0, size,
                   completeness, problems, meta is not None, dict((meta or {}).get("custom_data") or {}))


def _summary(path: pathlib.Path):
    """(schemas, channels, statistics, metadata records) from an intact MCAP file's index, else None."""
    from mcap.reader import make_reader
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            meta = list(reader.iter_metadata())
            return summary.schemas, summary.channels, summary.statistics, meta
    except Exception:  # truncated or corrupt: the caller scans the file record by record
        return None


def _type_name(schema_name: str) -> str:
    parts = schema_name.split("/")
    return schema_name if len(parts) == 3 else f"{parts[0]}/msg/{parts[-1]}"


def _qos_dicts(profiles) -> list[dict]:
    """rosbags' parsed offered QoS (either metadata form: YAML string or list) as rosbag2's v9 dicts."""
    return [{"history": q.history.name.lower(), "depth": q.depth, "reliability": q.reliability.name.lower(),
             "durability": q.durability.name.lower()} for q in profiles or []]


def _rosbags_info(bag, meta, problems) -> BagInfo:
    """Summary of a bag through rosbags (sqlite3, either compression): counts, schemas where the bag
    stores them, offered QoS, and start/end from the messages themselves (metadata can be later)."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.rosbag2 import Reader
    try:
        with Reader(bag) as r:
            topics = {c.topic: TopicSummary(
                c.topic, c.msgtype, c.msgcount,
                c.msgdef.data if c.msgdef and c.msgdef.format != MessageDefinitionFormat.NONE else "",
                _qos_dicts(getattr(c.ext, "offered_qos_profiles", [])), c.digest or "")
                for c in r.connections}
            spans = [(s.metadata.start_time, s.metadata.end_time - 1) for s in getattr(r.storage, "storages", [])
                     if getattr(s, "metadata", None) is not None and s.metadata.message_count]
            start = min([a for a, _ in spans] or [r.start_time])
            end = max([b for _, b in spans] or [r.end_time])
            info = BagInfo(str(bag), "sqlite3", sorted(p.name for p in bag.iterdir() if ".db3" in p.name),
                           topics, start, end, sum(p.stat().st_size for p in bag.iterdir() if p.is_file()),
                           json.loads(((meta or {}).get("custom_data") or {}).get("railvib_completeness", "{}")),
                           problems, meta is not None)
    except Exception as exc:
        raise BagError(f"{bag}: rosbags cannot open it: {exc}") from None
    return info


def iter_raw(path, topics=None, info: BagInfo | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, type, log_time_ns, serialized CDR bytes) in file order (log time order within a file);
    every message, whatever its time against metadata's; compressed messages decompressed."""
    bag = pathlib.Path(path)
    info = info or bag_info(bag)
    wanted = None if topics is None else set(topics)
    if wanted is not None and not wanted:
        return
    if info.storage == "sqlite3":
        from rosbags.rosbag2 import Reader
        with Reader(bag) as r:  # rosbags undoes file and message compression
            conns = [c for c in r.connections if wanted is None or c.topic in wanted]
            for c, t, raw in r.messages(connections=conns):
                yield c.topic, c.msgtype, t, bytes(raw)
        return
    schemas = {}
    for f in _mcap_files(bag, _metadata(bag)[0]):
        if _summary(f) is not None:  # intact: the indexed reader is faster
            from mcap.reader import make_reader
            with open(f, "rb") as fh:
                for sch, ch, m in make_reader(fh).iter_messages(topics=list(wanted) if wanted else None,
                                                                log_time_order=False):
                    data = _message_data(m.data)
                    if data is None:
                        _damaged_message(f, ch.topic, m.log_time)
                        continue
                    yield ch.topic, _type_name(sch.name) if sch else "?", m.log_time, data
            continue
        for kind, rec in scan_mcap(f):
            if kind == "schema":
                schemas[rec.id] = rec
            elif kind == "message":
                ch, m = rec
                if ch is None or (wanted is not None and ch.topic not in wanted):
                    continue
                sch = schemas.get(ch.schema_id)
                data = _message_data(m.data)
                if data is None:
                    _damaged_message(f, ch.topic, m.log_time)
                    continue
                yield ch.topic, _type_name(sch.name) if sch else "?", m.log_time, data


class Decoder:
    """Decodes serialized messages of any type: from the bag's own schema texts (MCAP; sqlite3 bags
    with ``message_definitions``), else from the .msg files installed here; ``problems`` names the
    topics it cannot decode (:meth:`can_decode` is False for their types)."""

    def __init__(self, info: BagInfo):
        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
        from railvib.io.msg_schema import message_definition_text
        self.ts = get_typestore(Stores.EMPTY)
        self.problems = []
        for t in info.topics.values():
            if t.type in self.ts.types:
                continue
            text, source = t.schema, "schema in the bag"
            if not text:
                try:
                    text, source = message_definition_text(t.type), "installed .msg"
                except (FileNotFoundError, ValueError):
                    self.problems.append(f"{t.name}: type {t.type} has no schema in the bag and is not "
                                         "installed here; not decoded")
                    continue
            try:
                if text.startswith("=" * 80 + "\nIDL: "):  # rosbag2's ros2idl: one IDL per type
                    for part in text.split("=" * 80 + "\n")[1:]:
                        self.ts.register(get_types_from_idl(part.split("\n", 1)[1]))
                else:
                    self.ts.register(get_types_from_msg(text, t.type))
            except Exception as exc:
                self.problems.append(f"{t.name}: {source} of {t.type} does not parse ({exc}); not decoded")

    def can_decode(self, type_name: str) -> bool:
        return type_name in self.ts.types

    def decode(self, type_name: str, data: bytes):
        return self.ts.deserialize_cdr(data, type_name)


def recover(path) -> dict:
    """Rewrite damaged MCAP files from their complete records; returns what was kept and lost."""
    bag = pathlib.Path(path)
    meta, _ = _metadata(bag)
    files = _mcap_files(bag, meta)
    if not files:
        raise BagError(f"{bag}: no .mcap files to recover")
    report = {"files": {}, "messages": 0}
    tmp_dir = bag / ".recover"
    if tmp_dir.exists():
        raise BagError(f"{tmp_dir}: exists from an earlier recovery; remove it first")
    writer = BagWriter(tmp_dir, split_bytes=1 << 62, split_s=1e12)
    completeness = {}
    custom = (meta or {}).get("custom_data") or {}
    for f in files:
        schemas, n, err = {}, 0, None
        for kind, rec in scan_mcap(f):
            if kind == "schema":
                schemas[rec.id] = rec
            elif kind == "channel":
                sch = schemas.get(rec.schema_id)
                qos = rec.metadata.get("offered_qos_profiles", "")
                if sch is not None:
                    writer.add_topic(rec.topic, _type_name(sch.name), yaml.safe_load(qos) if qos else [],
                                     rec.metadata.get("topic_type_hash", ""))
            elif kind == "message":
                ch, m = rec
                if ch is not None and ch.topic in writer.topics:
                    writer.write(ch.topic, bytes(m.data), m.log_time, m.publish_time)
                    n += 1
            elif kind == "metadata" and rec.name == "railvib_completeness":
                completeness = json.loads(rec.metadata.get("json", "{}"))
            elif kind == "end":
                err = rec
        report["files"][f.name] = {"messages": n, "damage": err}
        report["messages"] += n
    if not completeness:
        completeness = json.loads(custom.get("railvib_completeness", "{}"))
    writer.completeness = completeness
    writer.custom_data = {k: v for k, v in custom.items() if k != "railvib_completeness"}
    writer.custom_data["recovered_by"] = "railvib bag recover"
    writer.close()
    # swap in: originals kept as .damaged, the recovered file takes the bag's name
    for f in files:
        f.rename(f.with_suffix(".mcap.damaged"))
    new = tmp_dir / f"{tmp_dir.name}_0.mcap"
    target = bag / f"{bag.name}_recovered_0.mcap"
    new.rename(target)
    md = yaml.safe_load((tmp_dir / "metadata.yaml").read_text())
    info = md["rosbag2_bagfile_information"]
    info["relative_file_paths"] = [target.name]
    info["files"][0]["path"] = target.name
    (bag / "metadata.yaml").write_text(yaml.safe_dump(md, sort_keys=False))
    (tmp_dir / "metadata.yaml").unlink()
    tmp_dir.rmdir()
    report["file"] = target.name
    return report
