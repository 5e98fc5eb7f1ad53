"""The numpy VibrationChunk decoder (railvib.io.cdr_fast) against rosbags' decoder, message by
message, on bags written by rclpy serialization (bench/replay.py's write_bag), by hand-made
layouts that must fall back, and by the live recorder; analyze's report and bag info's
completeness unchanged by it."""
import json
import sys

import numpy as np
import pytest
import zstandard
from rclpy.serialization import serialize_message
from railvib_msgs.msg import VibrationChunk

from railvib.io import cdr_fast
from railvib.io.bag_writer import BagWriter
from railvib.io.bags import (Decoder, _sensor_chunks, bag_info, chunk_key, iter_raw, iter_sensor_batches, open_bag,
                             sensor_topic_names)
from tests.conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))

TYPE = "railvib_msgs/msg/VibrationChunk"
COLS = ("stamp_s", "sample_rate", "sequence", "run_id", "samples_per_axis", "flags", "gap_samples")


def fast_rows(bag):
    """Every sensor chunk as iter_sensor_batches gives it: (fields, float64 samples), and how many
    were read by the numpy path."""
    info, files, _records = open_bag(bag)
    problems = []
    out, fast = [], 0
    for b in iter_sensor_batches(bag, info, files, sensor_topic_names(info), Decoder(info), problems):
        smp = b.samples()
        cols = [b.column(k) for k in COLS]
        fast += sum(len(pos) for pos, _rows in b._groups)
        for i in range(len(b)):
            out.append(((b.topic[i], b.frame_id[i], b.sensor_id[i], tuple(b.axes[i]), b.kind[i], b.quantity[i],
                         b.unit[i], *[c[i] for c in cols]), smp[i]))
    return out, fast, problems


def rosbags_rows(bag):
    """The same from the mcap library's reader and rosbags' deserializer."""
    info = bag_info(bag, completeness=False)
    dec = Decoder(info)
    out = []
    for topic, type_name, _t, data in iter_raw(bag, sensor_topic_names(info), info):
        m = dec.decode(type_name, data)
        st = m.header.stamp
        out.append(((topic, m.header.frame_id, m.sensor_id, tuple(m.axes), int(m.kind), m.quantity, m.unit,
                     st.sec + st.nanosec * 1e-9, float(m.sample_rate), int(m.sequence), int(getattr(m, "run_id", 0)),
                     int(m.samples_per_axis), int(m.flags), int(m.gap_samples)),
                    np.asarray(m.samples, dtype=np.float64).reshape(len(m.axes), int(m.samples_per_axis))))
    return out


def assert_same(got, ref):
    assert len(got) == len(ref)
    for (f, s), (rf, rs) in zip(got, ref):
        assert f == rf
        assert all(type(a) is type(b) for a, b in zip(f, rf)), (f, rf)
        assert s.dtype == np.float64 and s.shape == rs.shape and np.array_equal(s, rs)


def msg(sensor="s0", axes=("z", "x", "y"), n=102, k=0, t=1.8e9, frame="foundation", run_id=7, flags=0, gap=0,
        rng=None, quantity="velocity", unit="m/s", kind=0):
    m = VibrationChunk(sensor_id=sensor, axes=list(axes), sample_rate=2048.0, sequence=k, samples_per_axis=n,
                       quantity=quantity, unit=unit, run_id=run_id, flags=flags, gap_samples=gap, kind=kind)
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), int(round((t - int(t)) * 1e9)) % 10**9
    m.header.frame_id = frame
    m.samples = (rng or np.random.default_rng(k)).standard_normal(len(axes) * n).astype(np.float32)
    return m


def test_replay_bag_every_field_equals_rosbags(tmp_path):
    from replay import write_bag
    write_bag(tmp_path / "b", 0.2, seed=3)   # 240 chunks of 4 sensors, a burst in the first 6 s
    got, fast, problems = fast_rows(tmp_path / "b")
    ref = rosbags_rows(tmp_path / "b")
    assert len(ref) == 4 * 240 and not problems
    assert_same(got, ref)
    assert fast == len(ref)   # rclpy leaves its padding bytes uninitialised: they must not matter


def test_layouts_that_differ_fall_back_and_still_equal_rosbags(tmp_path):
    """Within one topic and message length: strings of the same length but other content, a
    big-endian message, a zstd-compressed one; and 1 axis, empty strings, run_id and sequence
    above 2**63, no samples, a device gap, small chunks so that messages span several."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from railvib.io.msg_schema import message_definition_text
    ts = get_typestore(Stores.EMPTY)
    ts.register(get_types_from_msg(message_definition_text(TYPE), TYPE))
    w = BagWriter(tmp_path / "b", chunk_bytes=20_000)
    for s in ("s0", "s1", "brücke"):
        w.add_topic(f"/railvib/sensors/{s}", TYPE, [])
    t0 = 1.8e9
    for k in range(60):
        t = t0 + k * 0.05
        ms = [("s0", msg("s0", k=k, t=t, frame="foundation" if k % 7 else "basement!!")),   # same length
              ("s1", msg("s1", axes=("z",), n=51, k=k + 2**63, t=t, frame="", run_id=2**64 - 1,
                         flags=1 if k == 5 else 0, gap=9 if k == 5 else 0, quantity="", unit="")),
              ("brücke", msg("brücke", k=k, t=t, n=0 if k == 3 else 102, kind=2, quantity="force", unit="N"))]
        for s, m in ms:
            data = serialize_message(m)
            if s == "s0" and k == 11:   # the same message big-endian (rosbags' serializer)
                rm = ts.deserialize_cdr(data, TYPE)
                data = bytes(ts.serialize_cdr(rm, TYPE, little_endian=False))
                assert data[:2] == b"\x00\x00"
            if s == "s0" and k == 12:   # rosbag2's per-message compression
                data = zstandard.ZstdCompressor().compress(data)
            w.write(f"/railvib/sensors/{s}", data, int(t * 1e9))
    w.close()
    got, fast, problems = fast_rows(tmp_path / "b")
    ref = rosbags_rows(tmp_path / "b")
    assert len(ref) == 180 and not problems
    assert_same(got, ref)
    assert 100 < fast < 180


def test_layout_offsets_follow_cdr_alignment():
    """Offsets by hand (alignment counted from byte 4): encapsulation 0-4, stamp 4-12, frame_id "ab"
    12-19, pad 1, sensor_id "s" 20-26, kind 26, pad 1, quantity "" 28-33, pad 3, unit "" 36-41, pad 3,
    axes count 44, "z" 48-54, pad 6, sample_rate 60, sequence 68, run_id 76, samples_per_axis 84,
    count 88, 2 samples 92-100, flags 100, pad 2, gap_samples 104, end 108."""
    m = msg("s", axes=("z",), n=2, frame="ab", quantity="", unit="", k=5, run_id=9, flags=3, gap=4)
    data = serialize_message(m)
    lay = cdr_fast.parse_layout(data)
    assert (lay.off_tail, lay.off_samples, lay.off_flags, lay.off_gap, lay.size) == (60, 92, 100, 104, 108)
    assert len(data) == 108
    lay2, rows = cdr_fast.decode_one(data)
    assert (int(rows.sequence[0]), int(rows.run_id[0]), int(rows.flags[0]), int(rows.gap_samples[0])) == (5, 9, 3, 4)
    assert np.array_equal(rows.samples[0], np.asarray(m.samples, np.float32))
    assert cdr_fast.parse_layout(data[:-5]) is None          # cut: not this layout
    assert cdr_fast.parse_layout(b"\x00\x00" + data[2:]) is None   # big-endian: not read here


def _continuity_by_rosbags(bag):
    """bag info's completeness, computed the old way: every chunk decoded by rosbags, one by one."""
    from railvib.monitoring.continuity import StreamContinuity
    info, files, _r = open_bag(bag)
    topics = set(sensor_topic_names(info))
    cont = {t: StreamContinuity() for t in topics}
    dec = Decoder(info)
    for f in files:
        for topic, c in _sensor_chunks(f, topics, dec, info):
            cont[topic].add(*chunk_key(c))
    return {t: c.summary() for t, c in cont.items()}


def test_analyze_report_and_completeness_unchanged(tmp_path, monkeypatch):
    """A bag with chunks lost, a driver restart and a duplicate: bag info's completeness equals the
    one-by-one rosbags computation, and analyze's report (alarms, passages, metrics) is the same
    JSON with the numpy decoder as with rosbags' alone."""
    from railvib.analyze import analyze_bag
    from railvib.evaluation import EvaluationSettings
    from replay import write_bag
    src = tmp_path / "src"
    write_bag(src, 0.5, seed=4)
    w = BagWriter(tmp_path / "b")
    w.add_topic("/railvib/sensors/s0", TYPE, [])
    w.add_topic("/railvib/sensors/s1", TYPE, [])
    info = bag_info(src, completeness=False)
    dec = Decoder(info)
    for topic, type_name, t, data in iter_raw(src, ["/railvib/sensors/s0", "/railvib/sensors/s1"], info):
        m = dec.decode(type_name, data)
        k = int(m.sequence)
        if topic.endswith("s1") and 100 <= k < 104:
            continue                                        # lost in transport
        if topic.endswith("s1") and k >= 300:               # a restart: new run, sequences from 0
            mm = msg("s1", k=k - 300, t=m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, run_id=99)
            mm.samples = np.asarray(m.samples, np.float32)
            data = serialize_message(mm)
        w.write(topic, data, t)
        if topic.endswith("s0") and k == 50:
            w.write(topic, data, t)                         # a duplicate
    w.close()
    bag = tmp_path / "b"
    c = bag_info(bag).completeness
    ref = _continuity_by_rosbags(bag)
    for t in ref:
        assert c[t] == ref[t]
    assert c["/railvib/sensors/s1"]["lost_in_transport"] == 4 and c["/railvib/sensors/s1"]["restarts"] == 1
    assert c["/railvib/sensors/s0"]["duplicates"] == 1
    fast = analyze_bag(bag, EvaluationSettings())
    monkeypatch.setattr(cdr_fast, "SIGNATURE", "no fast layout")   # everything through rosbags
    _got, n_fast, _p = fast_rows(bag)
    assert n_fast == 0
    slow = analyze_bag(bag, EvaluationSettings())
    assert json.dumps(fast, sort_keys=True, default=str) == json.dumps(slow, sort_keys=True, default=str)
    assert fast["passages"]


def test_recorder_bag_every_field_equals_rosbags(ros_env, tmp_path):
    from tests.test_recording import record_session
    bag, drv, _, _err = record_session(ros_env, tmp_path, duration_s=4.0)
    assert drv.returncode == 0
    got, fast, problems = fast_rows(bag)
    ref = rosbags_rows(bag)
    assert len(ref) > 50 and not problems
    assert_same(got, ref)
    assert fast >= len(ref) - 4


def test_a_chunk_that_does_not_read_is_named_and_skipped(tmp_path):
    """An intact index over a chunk whose compression is unknown: its messages are left out,
    bag info names it, the other chunks are read."""
    from railvib.io.bags import _mcap_summary
    from replay import write_bag
    write_bag(tmp_path / "b", 1.0, seed=3)   # 4 MB chunks: two
    f = next((tmp_path / "b").glob("*.mcap"))
    ref = rosbags_rows(tmp_path / "b")
    s = _mcap_summary(f)
    assert len(s.chunk_indexes) >= 2
    ci = s.chunk_indexes[0]
    raw = bytearray(f.read_bytes())
    at = raw.index(b"zstd", ci.chunk_start_offset)
    raw[at:at + 4] = b"zstx"
    f.write_bytes(bytes(raw))
    got, _fast, problems = fast_rows(tmp_path / "b")
    assert len(problems) == 1 and "does not read" in problems[0] and "zstx" in problems[0]
    assert 0 < len(got) < len(ref)
    assert_same(got, ref[len(ref) - len(got):])   # the first chunk's messages are the ones missing
    assert any("does not read" in p for p in bag_info(tmp_path / "b").problems)


def test_a_sqlite3_bag_reads_the_same(tmp_path, monkeypatch):
    """A bag written by rosbags' sqlite3 writer: every field equals rosbags' own reading, and
    analyze's report is the same with the numpy decoder as without."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from railvib.analyze import analyze_bag
    from railvib.evaluation import EvaluationSettings
    from railvib.io.msg_schema import message_definition_text
    from replay import write_bag
    write_bag(tmp_path / "src", 0.2, seed=6)
    ts = get_typestore(Stores.LATEST)
    ts.register(get_types_from_msg(message_definition_text(TYPE), TYPE))
    conns = {}
    with Writer(tmp_path / "sq", version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        for topic, type_name, t, data in iter_raw(tmp_path / "src"):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, type_name, typestore=ts)
            w.write(conns[topic], t, data)
    got, fast, problems = fast_rows(tmp_path / "sq")
    ref = rosbags_rows(tmp_path / "sq")
    assert len(ref) == 4 * 240 and not problems and fast == 0   # message by message here
    assert_same(got, ref)
    a = analyze_bag(tmp_path / "sq", EvaluationSettings())
    monkeypatch.setattr(cdr_fast, "SIGNATURE", "no fast layout")
    b = analyze_bag(tmp_path / "sq", EvaluationSettings())
    assert json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)
