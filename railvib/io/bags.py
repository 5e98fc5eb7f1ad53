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
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
        return data["rosbag2_bagfile_information"], None
    except UnicodeDecodeError as exc:  # garbage bytes: a damaged or overwritten file
        return None, f"{p}: unreadable (not UTF-8 text: byte {exc.start}); reading the .mcap files directly"
    except (yaml.YAMLError, KeyError, TypeError, OSError) as exc:
        return None, f"{p}: unreadable ({' '.join(str(exc).split())}); reading the .mcap files directly"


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


def bag_info(path, completeness: bool = True) -> BagInfo:
    """What a bag holds. ``completeness``: per sensor topic recomputed from the chunks the files
    hold and the recorder's records of what it wrote and dropped (reads every sensor chunk)."""
    info, files, records = open_bag(path)
    if info.storage != "mcap":
        return info
    if completeness:
        info.completeness = _completeness(files, info, records)
    else:  # the last record as it is
        info.completeness = next((r for r in reversed(records) if r), {})
    return info


def open_bag(path):
    """(BagInfo without completeness, its MCAP files, the recorder's completeness records) of a
    bag; sqlite3 bags: (BagInfo with metadata's completeness, [], [])."""
    bag = pathlib.Path(path)
    if not bag.is_dir():
        raise BagError(f"{bag}: not a bag directory")
    meta, problem = _metadata(bag)
    problems = [problem] if problem else []
    storage = (meta or {}).get("storage_identifier") or ("mcap" if list(bag.glob("*.mcap")) else
                                                         "sqlite3" if list(bag.glob("*.db3")) else "")
    if storage == "sqlite3":
        return _rosbags_info(bag, meta, problems), [], []
    files = _mcap_files(bag, meta)
    if not files:
        raise BagError(f"{bag}: no .mcap or .db3 files")
    topics: dict[str, TopicSummary] = {}
    schemas = {}
    start, end = None, None
    records = []          # the recorder's completeness records (MCAP metadata, metadata.yaml)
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
            records += [_record(rec) for rec in meta_recs if rec.name == "railvib_completeness"]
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
                records.append(_record(rec))
            elif kind == "end" and rec:
                problems.append(rec + "; run: railvib bag recover " + str(bag))
    if meta:
        records.append(_loads((meta.get("custom_data") or {}).get("railvib_completeness", "{}")))
    if meta:
        for t in meta.get("topics_with_message_count", []):
            name = t["topic_metadata"]["name"]
            if name in topics and t["message_count"] != topics[name].count:
                problems.append(f"metadata.yaml counts {t['message_count']} messages on {name}, "
                                f"the files hold {topics[name].count}")
    size = sum(f.stat().st_size for f in files)
    info = BagInfo(str(bag), "mcap", [f.name for f in files], topics, start or 0, end or 0, size,
                   {}, problems, meta is not None, dict((meta or {}).get("custom_data") or {}))
    return info, files, records


def _loads(text) -> dict:
    try:
        d = json.loads(text or "{}")
    except ValueError:
        return {}
    return d if isinstance(d, dict) else {}


def _record(rec) -> dict:
    return _loads(rec.metadata.get("json", "{}"))


def _topic_messages(f: pathlib.Path, topics: set):
    """(topic, mcap Message) of every message on ``topics`` a file holds, in file order (scan_mcap:
    a damaged file up to its last whole record)."""
    for kind, rec in scan_mcap(f):
        if kind == "message":
            ch, m = rec
            if ch is not None and ch.topic in topics:
                yield ch.topic, m


def _sensor_chunks(f: pathlib.Path, topics: set, dec, info: BagInfo, problems=None):
    """(topic, chunk) of every sensor chunk a file holds (decoded with the bag's schemas)."""
    for topic, m in _topic_messages(f, topics):
        data = _message_data(bytes(m.data))
        if data is None:
            continue
        try:
            yield topic, dec.decode(info.topics[topic].type, data)
        except Exception as exc:
            if problems is not None:
                problems.append(f"{f.name}: a chunk on {topic} does not decode ({exc})")


def sensor_topic_names(info: BagInfo) -> list:
    """The bag's sensor chunk topics (railvib.topics.SENSOR_PREFIX, VibrationChunk)."""
    from railvib.topics import SENSOR_PREFIX, SENSOR_TYPE
    return [n for n, t in info.topics.items() if n.startswith(SENSOR_PREFIX) and t.type == SENSOR_TYPE]


def _mcap_summary(path: pathlib.Path):
    """The mcap Summary of an intact file (its statistics present), else None."""
    from mcap.reader import make_reader
    try:
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception:
        return None
    return summary if summary is not None and summary.statistics is not None else None


def iter_sensor_batches(path, info: BagInfo, files, topics, dec, problems: list, report_damaged: bool = False,
                        batch_size: int = 2000):
    """The sensor chunks (VibrationChunk) of ``topics`` in file order, as railvib.io.cdr_fast
    Batches (one per MCAP chunk of an intact file, else of ``batch_size`` messages), each
    message decoded once: read straight from the CDR bytes where they have the layout of the
    first message of their channel and length, by rosbags (the bag's schema) otherwise. A chunk
    that does not decode is named in ``problems`` and skipped; one whose zstd data is damaged is
    skipped (and said on stderr with ``report_damaged``)."""
    from railvib.io import cdr_fast
    from railvib.topics import SENSOR_TYPE
    wanted = set(topics)
    if not wanted:
        return
    fast = dec.can_decode(SENSOR_TYPE) and cdr_fast.signature(dec.ts, SENSOR_TYPE) == cdr_fast.SIGNATURE

    def fallback(fname):
        def one(topic, data, log_time, batch):
            data = _message_data(data)
            if data is None:
                if report_damaged:
                    _damaged_message(fname, topic, log_time)
                return
            got = cdr_fast.decode_one(data) if fast else None
            if got is not None:
                lay, r = got
                batch.add(topic, lay.frame_id, lay.sensor_id, lay.axes, float(r.stamp_s[0]), float(r.sample_rate[0]),
                          int(r.sequence[0]), int(r.run_id[0]), lay.samples_per_axis, int(r.flags[0]),
                          int(r.gap_samples[0]), r.samples[0], lay.kind, lay.quantity, lay.unit)
                return
            try:
                m = dec.decode(info.topics[topic].type, data)
            except Exception as exc:
                problems.append(f"{pathlib.Path(fname).name}: a chunk on {topic} does not decode ({exc})")
                return
            batch.add_message(topic, m)
        return one

    if info.storage != "mcap":
        batch, fb = cdr_fast.Batch(), fallback(path)
        for topic, _type, t, data in iter_raw(path, sorted(wanted), info):
            fb(topic, data, t, batch)
            if len(batch) >= batch_size:
                yield batch
                batch = cdr_fast.Batch()
        if len(batch):
            yield batch
        return
    for f in files:
        fb = fallback(f)
        summary = _mcap_summary(f)
        if summary is not None and summary.chunk_indexes:  # intact: chunk by chunk, many messages at once
            ids = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in wanted}
            if not ids:
                continue
            with open(f, "rb") as fh:
                for ci in summary.chunk_indexes:
                    if ci.message_index_offsets and not any(c in ci.message_index_offsets for c in ids):
                        continue
                    try:
                        buf = cdr_fast.chunk_records(fh, ci)
                    except Exception as exc:  # an index that says intact, a chunk that is not
                        problems.append(f"{f.name}: the chunk at offset {ci.chunk_start_offset} does not read "
                                        f"({type(exc).__name__}: {exc}); its messages skipped")
                        continue
                    offs, lens = cdr_fast.message_records(buf)
                    if not offs.size:
                        continue
                    ch, lt = cdr_fast.message_fields(buf, offs)
                    batch = cdr_fast.decode_records(buf, offs, lens, ch, ids, fb, lt, fast=fast)
                    if len(batch):
                        yield batch
            continue
        batch = cdr_fast.Batch()
        for topic, m in _topic_messages(f, wanted):
            fb(topic, bytes(m.data), m.log_time, batch)
            if len(batch) >= batch_size:
                yield batch
                batch = cdr_fast.Batch()
        if len(batch):
            yield batch


def feed_continuity(cont: dict, batch) -> None:
    """Every chunk of a Batch into its topic's StreamContinuity (``cont``: topic → it)."""
    by_topic = {}
    for i, t in enumerate(batch.topic):
        by_topic.setdefault(t, []).append(i)
    cols = [batch.column(k) for k in ("run_id", "sequence", "stamp_s", "samples_per_axis", "sample_rate",
                                      "flags", "gap_samples")]
    for t, idx in by_topic.items():
        c = cont.get(t)
        if c is None:
            continue
        if len(idx) == len(batch.topic):
            c.add_many(*cols)
        else:
            c.add_many(*[[col[i] for i in idx] for col in cols])


def chunk_key(c):
    """(run_id, sequence, stamp [s], samples_per_axis, sample_rate [Hz], flags, gap_samples) of a
    decoded VibrationChunk (run_id 0 for bags from before run_id)."""
    return (int(getattr(c, "run_id", 0)), int(c.sequence), c.header.stamp.sec + c.header.stamp.nanosec * 1e-9,
            int(c.samples_per_axis), float(c.sample_rate), int(c.flags), int(c.gap_samples))


def scan_continuity(files, info: BagInfo, dec=None):
    """({sensor topic: StreamContinuity} of the chunks the files hold, problems of chunks that do
    not decode)."""
    from railvib.monitoring.continuity import StreamContinuity
    sensors = sensor_topic_names(info)
    cont = {n: StreamContinuity() for n in sensors}
    undecodable = []
    if sensors:
        dec = dec or Decoder(info)
        for batch in iter_sensor_batches(info.path, info, files, sensors, dec, undecodable):
            feed_continuity(cont, batch)
    return cont, undecodable


def _completeness(files, info: BagInfo, records, cont=None, undecodable=None) -> dict:
    """Per sensor topic (railvib.monitoring.continuity) from the chunks the files hold, merged with
    the recorder's records (what it wrote, dropped, and the span it saw); ``_recorder``: drops of
    every topic. ``cont``, ``undecodable``: scan_continuity's result when the caller has it."""
    from railvib.monitoring.continuity import StreamContinuity
    from railvib.topics import SENSOR_PREFIX
    if cont is None:
        cont, undecodable = scan_continuity(files, info)
    if undecodable:
        info.problems.append(f"{undecodable[0]} (and {len(undecodable) - 1} more)" if len(undecodable) > 1
                             else undecodable[0])
    dropped = 0
    for rec in records:
        for topic, v in rec.items():
            if topic == "_recorder" and isinstance(v, dict):
                dropped = max(dropped, int(v.get("dropped_by_recorder", 0)))
            elif isinstance(v, dict) and v.get("state") is not None and topic.startswith(SENSOR_PREFIX):
                cont.setdefault(topic, StreamContinuity()).merge(v["state"])
    out = {}
    for topic, c in sorted(cont.items()):
        out[topic] = s = c.summary()
        if s["missing_from_files"]:
            info.problems.append(f"{topic}: {s['missing_from_files']} chunks the recorder wrote are not in the "
                                 "files (cut or damaged)")
    # a bag no railvib recorder wrote has no drop count at all (not 0)
    by_railvib = any(records) or any(k.startswith(("railvib", "resumed")) for k in info.custom_data)
    out["_recorder"] = {"dropped_by_recorder": dropped if by_railvib else None, "recorded_by_railvib": by_railvib}
    return out


def resume_state(path, tail_chunks: int = 2000) -> dict:
    """What a recorder continuing a bag needs: ``files`` (FileInfo, counted from the files),
    ``topics`` (TopicInfo), ``custom_data``, ``records`` (its completeness records) and ``tail``
    (per sensor topic the chunk keys, :func:`chunk_key`, of the last ``tail_chunks`` chunks of the
    last two files: the transient-local history that may arrive again)."""
    from collections import deque
    from railvib.io.bag_writer import FileInfo, TopicInfo
    from railvib.topics import SENSOR_PREFIX, SENSOR_TYPE
    bag = pathlib.Path(path)
    info = bag_info(bag, completeness=False)
    meta, _ = _metadata(bag)
    files = [f for f in _mcap_files(bag, meta)]
    topics = {n: TopicInfo(n, t.type, t.offered_qos, t.type_hash) for n, t in info.topics.items()}
    infos, records = [], []
    for f in files:
        fi = FileInfo(f.name)
        summary = _summary(f)
        if summary is not None:  # intact: its index counts
            _s, chans, stats, meta_recs = summary
            for ch in chans.values():
                if ch.topic in topics:
                    topics[ch.topic].count += stats.channel_message_counts.get(ch.id, 0)
            fi.count = stats.message_count
            fi.start_ns, fi.end_ns = stats.message_start_time, stats.message_end_time
            records += [_record(rec) for rec in meta_recs if rec.name == "railvib_completeness"]
            if fi.count:
                infos.append(fi)
            continue
        for kind, rec in scan_mcap(f):
            if kind == "message":
                ch, m = rec
                if ch is None or ch.topic not in topics:
                    continue
                topics[ch.topic].count += 1
                fi.start_ns = m.log_time if not fi.count else min(fi.start_ns, m.log_time)
                fi.end_ns = max(fi.end_ns, m.log_time)
                fi.count += 1
            elif kind == "metadata" and rec.name == "railvib_completeness":
                records.append(_record(rec))
        if fi.count:
            infos.append(fi)
    if meta:
        records.append(_loads((meta.get("custom_data") or {}).get("railvib_completeness", "{}")))
    sensors = {n for n, t in info.topics.items() if n.startswith(SENSOR_PREFIX) and t.type == SENSOR_TYPE}
    tail = {n: deque(maxlen=tail_chunks) for n in sensors}
    if sensors and tail_chunks:
        dec = Decoder(info)
        for f in files[-2:]:
            for topic, c in _sensor_chunks(f, sensors, dec, info):
                tail[topic].append(chunk_key(c))
    custom = dict((meta or {}).get("custom_data") or {})
    return {"files": infos, "topics": topics, "custom_data": custom, "records": records,
            "tail": {k: list(v) for k, v in tail.items()}, "damaged": [p for p in info.problems if "damaged" in p]}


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
            # the database files only: SQLite's -shm/-wal side files of an open database are not bag files
            info = BagInfo(str(bag), "sqlite3", sorted(p.name for p in bag.iterdir()
                                                       if p.name.endswith((".db3", ".db3.zstd"))),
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
    info = info or bag_info(bag, completeness=False)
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


def recover(path, progress=None, by: str = "railvib bag recover") -> dict:
    """Rewrite each damaged MCAP file from its complete records (the original kept as
    ``<name>.mcap.damaged``, the rewritten file under the original name; a file with nothing valid
    is only renamed) and rewrite ``metadata.yaml``. A bag whose files are all intact is left as it
    is (``healthy``). BagError: no valid MCAP data at all, or not enough free space (nothing is
    changed then, and no ``.recover/`` folder is left). ``progress``: a stream for a bar over the
    damaged files' kB (railvib.progress; None: quiet)."""
    import shutil
    from railvib.io.bag_writer import RESERVE_BYTES
    bag = pathlib.Path(path)
    if not bag.is_dir():
        raise BagError(f"{bag}: not a bag directory")
    meta, _ = _metadata(bag)
    files = _mcap_files(bag, meta)
    if not files:
        raise BagError(f"{bag}: no .mcap files to recover")
    tmp_dir = bag / ".recover"
    if tmp_dir.exists():  # left by an interrupted recovery (railvib's own scratch folder)
        shutil.rmtree(tmp_dir)
    damaged = [f for f in files if _summary(f) is None]
    report = {"files": {}, "messages": 0, "healthy": not damaged}
    if not damaged:
        for f in files:
            n = _summary(f)[2].message_count
            report["files"][f.name] = {"messages": n, "damage": None}
            report["messages"] += n
        return report
    need = sum(f.stat().st_size for f in damaged) + 2 * RESERVE_BYTES
    free = shutil.disk_usage(bag).free
    if free < need:
        raise BagError(f"{bag}: recovering needs about {need / 1e6:.1f} MB free on its disk, {free / 1e6:.1f} MB "
                       "are; free space, or copy the bag to another disk and recover it there")
    custom = dict((meta or {}).get("custom_data") or {})
    rewritten = {}
    from railvib.progress import Progress
    bar = Progress(max(1, sum(f.stat().st_size for f in damaged) // 1024), progress, "recover", "kB")
    read_kb = 0
    try:
        tmp_dir.mkdir()
        for f in damaged:
            writer = BagWriter(tmp_dir / f.stem, split_bytes=1 << 62, split_s=1e12)
            data_bytes = 0
            schemas, n, err, rec_json = {}, 0, None, None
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
                        data_bytes += len(m.data)
                        bar(min(read_kb + data_bytes // 1024, bar.total - 1))
                elif kind == "metadata" and rec.name == "railvib_completeness":
                    rec_json = _record(rec)
                elif kind == "end":
                    err = rec
            writer.completeness = rec_json or {}
            writer.close()
            report["files"][f.name] = {"messages": n, "damage": err}
            report["messages"] += n
            read_kb += f.stat().st_size // 1024
            if n:
                bar(read_kb if f is not damaged[-1] else bar.total)
            if n:
                rewritten[f] = tmp_dir / f.stem / f"{f.stem}_0.mcap"
        if not rewritten and len(damaged) == len(files):
            first = report["files"][damaged[0].name]["damage"] or "no messages"
            raise BagError(f"{damaged[0]}: no valid MCAP data ({first})" if len(damaged) == 1 else
                           f"{bag}: no valid MCAP data in any of its {len(damaged)} files ({first})")
        # swap in: originals kept as .damaged (a free name), the rewritten file takes the original's name
        for f in damaged:
            kept = f.with_name(f.name + ".damaged")
            i = 1
            while kept.exists():
                kept, i = f.with_name(f"{f.name}.damaged.{i}"), i + 1
            f.rename(kept)
            if f in rewritten:
                rewritten[f].rename(f)
        _rewrite_metadata(bag, custom, by)
    except OSError as exc:
        raise BagError(f"{bag}: recovery failed ({exc}); the bag is as it was"
                       if not any(f.with_name(f.name + ".damaged").exists() for f in damaged) else
                       f"{bag}: recovery failed while swapping files in ({exc})") from None
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return report


def _rewrite_metadata(bag: pathlib.Path, custom: dict, by: str = "railvib bag recover") -> None:
    """metadata.yaml from what the files hold now (the recorder's records kept); ``by``: who recovered."""
    import datetime
    state = resume_state(bag, tail_chunks=0)
    custom = {k: v for k, v in custom.items()}
    custom["recovered_by"] = by
    custom["recovered_at"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    w = BagWriter(bag, files=state["files"], topics=state["topics"], custom_data=custom, open_file=False)
    w.completeness = _loads(custom.get("railvib_completeness", "{}")) or next(
        (r for r in reversed(state["records"]) if r), {})
    w.write_metadata()
