"""railvib_msgs/msg/VibrationChunk read straight from MCAP/CDR bytes with numpy.

A chunk stream's messages share their layout: the strings (frame_id, sensor_id, quantity, unit,
axes) and the sample count are the same from one message to the next, so every field sits at the
same offset. :func:`parse_layout` reads one message field by field (little-endian CDR, XCDR1
alignment counted from the end of the 4-byte encapsulation header), and :func:`decode_rows`
reads the fields of many messages of the same length at once (``np.ndarray`` views at those
offsets), after checking that their fixed bytes (encapsulation, strings, padding, sample counts)
equal the first one's. A message that does not match is left to the caller (rosbags' decoder).

:func:`iter_mcap_messages` walks an intact MCAP file's chunks (zstd, lz4 or none) and gives, per
chunk, the decompressed records and where each message lies in them, without a Python object per
message.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

TYPE = "railvib_msgs/msg/VibrationChunk"

#: the field list this decoder knows (rosbags' field definitions, flattened)
SIGNATURE = ("header:{stamp:{sec:int32,nanosec:uint32},frame_id:string},sensor_id:string,kind:uint8,"
             "quantity:string,unit:string,axes:string[],sample_rate:float64,sequence:uint64,run_id:uint64,"
             "samples_per_axis:uint32,samples:float32[],flags:uint16,gap_samples:uint32")

_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")
_TAIL = struct.Struct("<dQQI")


def signature(ts, typename: str) -> str:
    """The flattened field list of ``typename`` in a rosbags typestore (SIGNATURE's form)."""
    def one(name):
        parts = []
        for fname, (node, desc) in ts.fielddefs[name][1]:
            kind = getattr(node, "name", str(node))
            if kind == "BASE":
                parts.append(f"{fname}:{desc[0]}")
            elif kind == "NAME":
                parts.append(f"{fname}:{{{one(desc)}}}")
            elif kind == "SEQUENCE" and getattr(desc[0][0], "name", "") == "BASE" and not desc[1]:
                parts.append(f"{fname}:{desc[0][1][0]}[]")
            else:
                parts.append(f"{fname}:?")
        return ",".join(parts)
    return one(typename)


@dataclass
class Layout:
    """Where one message's fields lie [bytes from the start of the data, encapsulation included]
    and the values of its strings."""
    size: int                 # bytes of the message (up to 3 bytes of trailing padding included)
    frame_id: str
    sensor_id: str
    kind: int
    quantity: str
    unit: str
    axes: tuple
    fixed: tuple              # (start, end) of the bytes that fix the layout (not the padding)
    fixed_end: int            # the end of the strings (then sample_rate, 8-aligned)
    off_tail: int             # sample_rate f8, sequence u64, run_id u64, samples_per_axis u32
    samples_per_axis: int
    n_samples: int
    off_samples: int          # the float32 samples (after their u32 count)
    off_flags: int            # u16
    off_gap: int              # u32


def _string(data, pos, fixed):
    """(text, next position) of a CDR string at ``pos`` (4-aligned), its bytes appended to
    ``fixed``; ValueError if malformed."""
    (n,) = _U32.unpack_from(data, pos)
    end = pos + 4 + n
    if n < 1 or end > len(data) or data[end - 1] != 0:
        raise ValueError("bad string")
    fixed.append((pos, end))
    return bytes(data[pos + 4:end - 1]).decode(), end


def _align(pos: int, n: int) -> int:
    """``pos`` rounded up to a multiple of ``n`` counted from byte 4 (after the encapsulation)."""
    return pos + (-(pos - 4)) % n


def parse_layout(data) -> Layout | None:
    """The layout of one serialized VibrationChunk (little-endian CDR), None if it is not one."""
    try:
        if len(data) < 16 or data[0] != 0 or data[1] != 1:
            return None
        fixed = [(0, 2)]      # the encapsulation kind (its options bytes are not read)
        pos = 12
        frame_id, pos = _string(data, pos, fixed)
        sensor_id, pos = _string(data, _align(pos, 4), fixed)
        kind = data[pos]
        fixed.append((pos, pos + 1))
        quantity, pos = _string(data, _align(pos + 1, 4), fixed)
        unit, pos = _string(data, _align(pos, 4), fixed)
        pos = _align(pos, 4)
        (n_axes,) = _U32.unpack_from(data, pos)
        if n_axes > len(data):
            return None
        fixed.append((pos, pos + 4))
        pos += 4
        axes = []
        for _ in range(n_axes):
            a, pos = _string(data, _align(pos, 4), fixed)
            axes.append(a)
        fixed_end = pos
        off_tail = _align(pos, 8)
        off_spa = off_tail + 24
        _fs, _seq, _run, spa = _TAIL.unpack_from(data, off_tail)
        (n,) = _U32.unpack_from(data, off_spa + 4)
        fixed.append((off_spa, off_spa + 8))    # samples_per_axis and the sample count
        off_samples = off_spa + 8
        off_flags = off_samples + 4 * n
        off_gap = _align(off_flags + 2, 4)
        end = off_gap + 4
        if not end <= len(data) <= end + 3:
            return None
        return Layout(len(data), frame_id, sensor_id, int(kind), quantity, unit, tuple(axes), tuple(fixed), fixed_end,
                      off_tail, int(spa), int(n), off_samples, off_flags, off_gap)
    except (struct.error, ValueError, IndexError, UnicodeDecodeError):
        return None


@dataclass
class Rows:
    """The fields of n messages of one layout: arrays of n, ``samples`` [n, n_samples] float32."""
    layout: Layout
    sec: np.ndarray
    nanosec: np.ndarray
    sample_rate: np.ndarray
    sequence: np.ndarray
    run_id: np.ndarray
    samples: np.ndarray
    flags: np.ndarray
    gap_samples: np.ndarray

    @property
    def stamp_s(self) -> np.ndarray:
        """sec + nanosec·1e-9 [s] (float64, as ``sec + nanosec * 1e-9`` in Python)."""
        return self.sec.astype(np.float64) + self.nanosec.astype(np.float64) * 1e-9


def _field(buf, offset, stride, n, dtype, count=None):
    """A view of a field of ``n`` rows ``stride`` bytes apart in ``buf``."""
    dt = np.dtype(dtype)
    if count is None:
        return np.ndarray((n,), dt, buffer=buf, offset=offset, strides=(stride,))
    return np.ndarray((n, count), dt, buffer=buf, offset=offset, strides=(stride, dt.itemsize))


def matching(buf, offset: int, stride: int, n: int, layout: Layout, template) -> np.ndarray:
    """Which of ``n`` messages (lengths equal to ``layout.size``, at ``offset + k·stride`` in
    ``buf``) have the fixed bytes of ``template`` (a message of that layout; padding, whose bytes
    a writer may leave uninitialised, is not compared) [bool, n]."""
    t = np.frombuffer(template, np.uint8)
    cols = np.concatenate([np.arange(a, b) for a, b in layout.fixed])
    end = int(cols[-1]) + 1
    return np.all(_field(buf, offset, stride, n, np.uint8, end)[:, cols] == t[cols], axis=1)


def decode_rows(buf, offset: int, stride: int, n: int, layout: Layout) -> Rows:
    """The fields of ``n`` messages of ``layout`` at ``offset + k·stride`` in ``buf`` (views into it)."""
    o = offset
    return Rows(layout, _field(buf, o + 4, stride, n, "<i4"), _field(buf, o + 8, stride, n, "<u4"),
                _field(buf, o + layout.off_tail, stride, n, "<f8"), _field(buf, o + layout.off_tail + 8, stride, n, "<u8"),
                _field(buf, o + layout.off_tail + 16, stride, n, "<u8"),
                _field(buf, o + layout.off_samples, stride, n, "<f4", layout.n_samples),
                _field(buf, o + layout.off_flags, stride, n, "<u2"), _field(buf, o + layout.off_gap, stride, n, "<u4"))


def decode_one(data):
    """(layout, Rows of one) of one message, None if it is not a little-endian VibrationChunk."""
    lay = parse_layout(data)
    if lay is None:
        return None
    return lay, decode_rows(data, 0, lay.size, 1, lay)


# ---------------------------------------------------------------------------------------------
_CHUNK_HEAD = struct.Struct("<BQQQQI")       # opcode, record length, start, end, uncompressed size, crc
_REC = struct.Struct("<BQ")
_OP_MESSAGE, _OP_CHUNK = 0x05, 0x06


def _decompress(compression: str, data, size: int) -> bytes:
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    if compression == "":
        return bytes(data)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def chunk_records(fh, chunk_index) -> bytes:
    """The decompressed records of the chunk a ChunkIndex points to."""
    fh.seek(chunk_index.chunk_start_offset)
    raw = fh.read(chunk_index.chunk_length)
    op, _ln, _s, _e, size, _crc = _CHUNK_HEAD.unpack_from(raw, 0)
    if op != _OP_CHUNK:
        raise ValueError("not a chunk record")
    pos = _CHUNK_HEAD.size
    (nc,) = _U32.unpack_from(raw, pos)
    compression = raw[pos + 4:pos + 4 + nc].decode()
    pos += 4 + nc
    (nd,) = struct.unpack_from("<Q", raw, pos)
    return _decompress(compression, memoryview(raw)[pos + 8:pos + 8 + nd], size)


def message_records(buf: bytes):
    """(record offsets, data lengths) of the Message records in decompressed chunk records [int64]."""
    offs, lens = [], []
    pos, end = 0, len(buf)
    unpack = _REC.unpack_from
    while pos + 9 <= end:
        op, ln = unpack(buf, pos)
        if pos + 9 + ln > end:   # cut: not a whole record
            break
        if op == _OP_MESSAGE and ln >= 22:
            offs.append(pos)
            lens.append(ln - 22)
        pos += 9 + ln
    return np.asarray(offs, np.int64), np.asarray(lens, np.int64)


def message_fields(buf: bytes, offs: np.ndarray):
    """(channel ids, log times [ns]) of Message records at ``offs`` in ``buf``."""
    a = np.frombuffer(buf, np.uint8)
    ch = a[offs[:, None] + np.arange(9, 11)].copy().view("<u2")[:, 0]
    lt = a[offs[:, None] + np.arange(15, 23)].copy().view("<u8")[:, 0]
    return ch, lt


def iter_mcap_chunks(path, summary):
    """(records, message offsets, data lengths, channel ids, log times) per chunk of an intact MCAP
    file, in file order; a message's data is ``records[off + 31 : off + 31 + length]``."""
    with open(path, "rb") as fh:
        for ci in summary.chunk_indexes:
            buf = chunk_records(fh, ci)
            offs, lens = message_records(buf)
            if not offs.size:
                continue
            ch, lt = message_fields(buf, offs)
            yield buf, offs, lens, ch, lt


DATA_OFFSET = 31   # a Message record's data, from the record's start: opcode, length, 22 bytes of header


# ---------------------------------------------------------------------------------------------
_COLUMNS = (("stamp_s", np.float64), ("sample_rate", np.float64), ("sequence", np.uint64), ("run_id", np.uint64),
            ("samples_per_axis", np.int64), ("flags", np.int64), ("gap_samples", np.int64))


class Batch:
    """Decoded VibrationChunks in file order: per message its topic, strings, header fields
    (:meth:`column`) and samples (:meth:`samples`); built by :func:`decode_records` or message by
    message (:meth:`add`, :meth:`add_message`)."""

    def __init__(self):
        self.topic, self.frame_id, self.sensor_id, self.axes = [], [], [], []
        self.kind, self.quantity, self.unit = [], [], []
        self._cols = {k: [] for k, _dt in _COLUMNS}
        self._samples = []        # per message: a float32 array (axis-major)
        self._groups = []         # (positions [int], float32 rows [len, n]): messages read at once

    def __len__(self):
        return len(self.topic)

    def add(self, topic, frame_id, sensor_id, axes, stamp_s, sample_rate, sequence, run_id, samples_per_axis,
            flags, gap_samples, samples, kind=0, quantity="", unit=""):
        """One message's fields (``samples`` a float32 array, axis-major)."""
        self.topic.append(topic)
        self.frame_id.append(frame_id)
        self.sensor_id.append(sensor_id)
        self.axes.append(tuple(axes))
        self.kind.append(kind)
        self.quantity.append(quantity)
        self.unit.append(unit)
        for (k, _dt), v in zip(_COLUMNS, (stamp_s, sample_rate, sequence, run_id, samples_per_axis, flags,
                                          gap_samples)):
            self._cols[k].append(v)
        self._samples.append(samples)

    def add_message(self, topic, m):
        """One message decoded by rosbags."""
        st = m.header.stamp
        self.add(topic, m.header.frame_id, m.sensor_id, list(m.axes), st.sec + st.nanosec * 1e-9, float(m.sample_rate),
                 int(m.sequence), int(getattr(m, "run_id", 0)), int(m.samples_per_axis), int(m.flags),
                 int(m.gap_samples), np.asarray(m.samples), int(m.kind), m.quantity, m.unit)

    def column(self, name) -> list:
        """A header field of every message as Python numbers (stamp_s [s], sample_rate [Hz]: float;
        sequence, run_id, samples_per_axis, flags, gap_samples: int)."""
        return self._cols[name]

    def samples(self) -> list:
        """Every message's samples as float64 [n_axes, samples_per_axis] (ValueError if the count
        does not fit, as numpy's reshape)."""
        spa = self._cols["samples_per_axis"]
        out = [None if s is None else np.asarray(s, dtype=np.float64).reshape(len(self.axes[i]), spa[i])
               for i, s in enumerate(self._samples)]
        for pos, rows in self._groups:
            i0 = pos[0]
            na, n = len(self.axes[i0]), spa[i0]
            f64 = rows.astype(np.float64)
            f64 = f64.reshape(len(pos), na, n) if f64.shape[1] == na * n else [r.reshape(na, n) for r in f64]
            for i, v in zip(pos, f64):
                out[i] = v
        return out


def decode_records(buf, offs, lens, ch, topics: dict, fallback, log_times=None, fast: bool = True) -> Batch:
    """The VibrationChunks of one MCAP chunk's records (:func:`iter_mcap_chunks`) on the channels
    ``topics`` ({channel id: topic}), in file order. Groups of one channel and length are read at
    once where their fixed bytes match (:func:`matching`); every other message goes through
    ``fallback(topic, data, log_time [ns], batch)``, which adds it to a Batch (or not)."""
    ids = np.fromiter(topics, np.int64, len(topics))
    sel = np.flatnonzero(np.isin(ch, ids))
    batch = Batch()
    m = sel.size
    if not m:
        return batch
    doff = offs[sel] + DATA_OFFSET
    dlen = lens[sel]
    chs = ch[sel].astype(np.int64)
    gid = np.full(m, -1, np.int64)        # per message: its fast group, -1: the fallback's
    row = np.zeros(m, np.int64)
    cols = {k: np.zeros(m, dt) for k, dt in _COLUMNS}
    groups = []                            # (layout, topic, Rows)
    if fast:
        key = chs * (1 << 32) + dlen
        for kv in np.unique(key):
            idx = np.flatnonzero(key == kv)
            c, ln, o0 = int(chs[idx[0]]), int(dlen[idx[0]]), int(doff[idx[0]])
            lay = parse_layout(memoryview(buf)[o0:o0 + ln])
            if lay is None or lay.size != ln:
                continue
            o = doff[idx]
            if idx.size == 1 or np.all(np.diff(o) == o[1] - o[0]):
                base, first, stride = buf, o0, int(o[1] - o[0]) if idx.size > 1 else ln
            else:
                base = np.empty((idx.size, ln), np.uint8)
                src = np.frombuffer(buf, np.uint8)
                for k, ok in enumerate(o.tolist()):
                    base[k] = src[ok:ok + ln]
                first, stride = 0, ln
            ok = matching(base, first, stride, idx.size, lay, bytes(memoryview(buf)[o0:o0 + ln]))
            if not ok.any():
                continue
            rows = decode_rows(base, first, stride, idx.size, lay)
            hit = idx[ok]
            gid[hit] = len(groups)
            row[hit] = np.flatnonzero(ok)
            for k, v in (("stamp_s", rows.stamp_s), ("sample_rate", rows.sample_rate), ("sequence", rows.sequence),
                         ("run_id", rows.run_id), ("flags", rows.flags), ("gap_samples", rows.gap_samples)):
                cols[k][hit] = v[ok]
            cols["samples_per_axis"][hit] = lay.samples_per_axis
            groups.append((lay, topics[c], rows))
    keep = gid >= 0
    slow = np.flatnonzero(~keep).tolist()
    side = Batch()
    side_of = {}
    for i in slow:
        o, ln = int(doff[i]), int(dlen[i])
        n0 = len(side)
        fallback(topics[int(chs[i])], buf[o:o + ln], None if log_times is None else int(log_times[sel[i]]), side)
        if len(side) > n0:
            side_of[i] = n0
            keep[i] = True
            for k, _dt in _COLUMNS:
                cols[k][i] = side._cols[k][n0]
    pos = np.flatnonzero(keep)
    g = gid[pos].tolist()
    for k, _dt in _COLUMNS:
        batch._cols[k] = cols[k][pos].tolist()
    lays = [(lay, topic) for lay, topic, _r in groups]
    for j, (i, gi) in enumerate(zip(pos.tolist(), g)):
        if gi >= 0:
            lay, topic = lays[gi]
            batch.topic.append(topic)
            batch.frame_id.append(lay.frame_id)
            batch.sensor_id.append(lay.sensor_id)
            batch.axes.append(lay.axes)
            batch.kind.append(lay.kind)
            batch.quantity.append(lay.quantity)
            batch.unit.append(lay.unit)
            batch._samples.append(None)
        else:
            n0 = side_of[i]
            batch.topic.append(side.topic[n0])
            batch.frame_id.append(side.frame_id[n0])
            batch.sensor_id.append(side.sensor_id[n0])
            batch.axes.append(side.axes[n0])
            batch.kind.append(side.kind[n0])
            batch.quantity.append(side.quantity[n0])
            batch.unit.append(side.unit[n0])
            batch._samples.append(side._samples[n0])
    gp = gid[pos]
    for k, (_lay, _topic, rows) in enumerate(groups):
        mine = np.flatnonzero(gp == k)
        batch._groups.append((mine.tolist(), rows.samples[row[pos[mine]]]))
    return batch
