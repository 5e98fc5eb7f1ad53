"""Recording and replay: bags from live nodes read by two independent readers, crash recovery,
replay through the live comparator against the offline analysis, other writers' bags, bad bags."""
import json
import os


import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from railvib.analyze import analyze_bag
from railvib.evaluation import EvaluationSettings
from railvib.io.bags import BagError, bag_info, recover
from tests.conftest import ROOT, start, stop, track
from tests.helpers.records import burst, sensors_yaml, write_csv
from tests.helpers.waits import echo_to_file, wait_for, watch


def node(module, env, *, preexec_fn=None, **params):
    args = [sys.executable, "-m", module, "--ros-args"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return track(subprocess.Popen(args, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True, preexec_fn=preexec_fn), env)


def record_session(env, tmp_path, duration_s=10.0, peak=8e-3, kill_recorder_after=None, recorder_kw=None):
    """driver (file, real time) + comparator + recorder; returns (bag dir, driver chunk count, kill time)."""
    t, v = burst(1024.0, duration_s, peak, f_hz=8.0, at_s=duration_s / 2)
    rec = write_csv(tmp_path / "rec.csv", t, {"z": v})
    sens = sensors_yaml(tmp_path / "s.yaml", rec, sensor_id="geo1", pace="realtime")
    bags = tmp_path / "bags"
    diag, seen = echo_to_file(env, tmp_path / "diag.jsonl", "/diagnostics")
    recorder = node("nodes.recorder", env, campaign="test", bags_dir=str(bags), **(recorder_kw or {}))
    comp = node("nodes.comparator", env)
    seen.wait_status("railvib recorder", alive=(recorder,))    # both up and spinning: they subscribe
    seen.wait_status("railvib comparator", alive=(comp,))      # within 1 s of the topic appearing
    drv = node("nodes.sensor_driver", env, sensors_file=str(sens))
    published = int(np.ceil(duration_s * 1024 / 51))
    t_kill = None
    if kill_recorder_after:
        # killed once it has recorded that long of the record
        seen.wait_status("railvib recorder: /railvib/sensors/geo1",
                         lambda _l, _m, v: int(v["held"]) >= kill_recorder_after * 1024 / 51, alive=(recorder, drv))
        t_kill = time.time()
        recorder.send_signal(signal.SIGKILL)
    drv.wait(duration_s + 60)
    # the comparator has judged all it got (nothing for 1 s); the recorder has the last chunk
    seen.wait_status("railvib comparator: sensor geo1", lambda _l, _m, v: float(v["silent_s"]) >= 1.0,
                     after=seen.mark(), alive=(comp,))
    if not kill_recorder_after:
        seen.wait_status("railvib recorder: /railvib/sensors/geo1",
                         lambda _l, _m, v: int(v.get("last_sequence", -1)) >= published - 1, alive=(recorder,))
    stop(comp)
    out, err = stop(recorder)
    stop(diag)
    bag = next((bags / "test").iterdir())
    return bag, drv, t_kill, err


def test_bag_from_live_nodes_reads_identically_in_rosbags_and_mcap(ros_env, tmp_path):
    bag, drv, _, err = record_session(ros_env, tmp_path)
    assert drv.returncode == 0
    # reader 1: rosbags (independent rosbag2 implementation), through metadata.yaml
    from rosbags.rosbag2 import Reader
    by_rosbags = {}
    with Reader(bag) as r:
        for c, _t, raw in r.messages():
            by_rosbags.setdefault(c.topic, []).append(bytes(raw))
        counts_meta = {c.topic: c.msgcount for c in r.connections}
    # reader 2: the mcap library on the files themselves
    from mcap.reader import make_reader
    by_mcap = {}
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            reader = make_reader(fh)
            assert reader.get_header().profile == "ros2"
            summary = reader.get_summary()
            for ch in summary.channels.values():
                assert ch.message_encoding == "cdr" and "offered_qos_profiles" in ch.metadata
                assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            for sch in summary.schemas.values():
                assert sch.encoding == "ros2msg"
                if sch.name == "railvib_msgs/msg/VibrationAlarm":
                    assert "MSG: std_msgs/Header" in sch.data.decode() and "MSG: builtin_interfaces/Time" in sch.data.decode()
            chunk_comp = {c.compression for c in summary.chunk_indexes}
            assert chunk_comp == {"zstd"}
            for _s, ch, msg in reader.iter_messages(log_time_order=False):
                by_mcap.setdefault(ch.topic, []).append(bytes(msg.data))
            assert {m.name for m in reader.iter_metadata()} >= {"rosbag2", "railvib_completeness"}
    # (a topic the recorder subscribed to that published nothing yet, e.g. /railvib/passages on a
    # loaded machine, is a connection with 0 messages: in metadata.yaml, in neither reader's messages)
    assert by_rosbags.keys() == by_mcap.keys()
    assert {k: n for k, n in counts_meta.items() if n} == {k: len(v) for k, v in by_mcap.items()}
    for topic in by_mcap:   # the same messages; their order may differ: rosbags yields by log time, the mcap
        # reader above in file order, and history received late is logged at its (earlier) publish time
        assert sorted(by_rosbags[topic]) == sorted(by_mcap[topic]), topic
    # every chunk the driver published is in the bag (transient local sensor topics)
    chunks = len(by_mcap["/railvib/sensors/geo1"])
    assert chunks == int(np.ceil(10.0 * 1024 / 51))
    info = bag_info(bag)
    c = info.completeness["/railvib/sensors/geo1"]
    assert c["completeness"] == 1.0 and c["lost_in_transport"] == 0 and c["first_sequence"] == 0
    assert {"/railvib/alarms", "/railvib/metrics", "/diagnostics", "/rosout"} <= set(info.topics)
    # the CLI shows it, and export writes JSON lines that validate against msgs_json/
    out = subprocess.run([sys.executable, "-m", "railvib.cli", "bag", "info", str(bag)], capture_output=True,
                         text=True, cwd=ROOT)
    assert "/railvib/sensors/geo1: 100.000 %" in out.stdout
    import jsonschema
    from railvib.io.bag_export import export
    files = export(bag, tmp_path / "export", ["/railvib/alarms", "/railvib/sensors/geo1"])
    schema = json.loads((ROOT / "msgs_json" / "railvib_msgs.VibrationAlarm.schema.json").read_text())
    lines = (tmp_path / "export" / "railvib__alarms.jsonl").read_text().splitlines()
    assert lines
    for line in lines:
        jsonschema.validate(json.loads(line)["msg"], schema)
    csv_rows = (tmp_path / "export" / "railvib__sensors__geo1.csv").read_text().splitlines()
    assert len(csv_rows) == 1 + 10 * 1024 and any(p.suffix == ".csv" for p in files)


def test_sigkilled_recorder_is_recovered_with_at_most_one_second_missing(ros_env, tmp_path):
    bag, drv, t_kill, _ = record_session(ros_env, tmp_path, duration_s=10.0, kill_recorder_after=6.0)
    info = bag_info(bag)
    assert any("damaged" in p or "recover" in p for p in info.problems) or info.message_count > 0
    rep = recover(bag)
    assert rep["messages"] > 0 and list(bag.glob("*.mcap.damaged"))
    info = bag_info(bag)
    assert info.problems == [], info.problems
    from rosbags.rosbag2 import Reader
    with Reader(bag) as r:  # the recovered bag is a valid rosbag2 bag for an independent reader
        stamps = [t for c, t, _ in r.messages() if c.topic == "/railvib/sensors/geo1"]
    assert stamps
    # chunks are received in real time: the last recovered one is within 1 s of the kill
    last_rx = max(stamps) / 1e9
    assert t_kill - last_rx <= 1.0, t_kill - last_rx


def test_replay_through_the_live_comparator_matches_offline_analysis(ros_env, tmp_path):
    bag, _, _, _ = record_session(ros_env, tmp_path, duration_s=12.0, peak=7e-3)
    offline = analyze_bag(bag, EvaluationSettings())
    diag, seen = echo_to_file(ros_env, tmp_path / "diag2.jsonl", "/diagnostics")
    comp = node("nodes.comparator", ros_env)
    sub, got = echo_to_file(ros_env, tmp_path / "live.jsonl", "/railvib/passages", "/railvib/alarms")
    seen.wait_status("railvib comparator", alive=(comp,))
    # railvib play waits (up to --wait-subscribers) for the comparator to match
    play = subprocess.run([sys.executable, "-m", "railvib.cli", "play", str(bag), "--fast", "--wait-subscribers", "60",
                           "--topics", "/railvib/sensors/geo1"], env=ros_env, cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert play.returncode == 0, play.stderr
    # every chunk judged: the comparator got nothing for 1 s (its alarms and passage reach the echo)
    seen.wait_status("railvib comparator: sensor geo1", lambda _l, _m, v: float(v["silent_s"]) >= 1.0,
                     after=seen.mark(), alive=(comp,))
    # the echo has as many passages and alarms as the offline analysis (compared one by one below)
    try:
        wait_for(lambda: len(got.messages("/railvib/passages")) >= len(offline["passages"]) and
                 len(got.messages("/railvib/alarms")) >= len(offline["alarms"]), what="the live passages and alarms")
    except AssertionError:
        pass
    stop(comp)
    stop(sub)
    stop(diag)
    recs = got.read()
    passages = [r["msg"] for r in recs if r["topic"] == "/railvib/passages"]
    assert len(passages) == len(offline["passages"]) == 1
    live = passages[0]["sensors"][0]
    off = offline["passages"][0]["sensors"][0]
    assert live["measured_ppv"] == pytest.approx(off[2], rel=1e-9)
    assert live["measured_kb_fmax"] == pytest.approx(off[3], rel=1e-9)
    assert live["measured_ppv"] == pytest.approx(offline["channels"]["geo1/z"]["ppv_mm_s"] / 1e3, rel=1e-9)
    live_alarms = [(r["msg"]["severity"], r["msg"]["standard"], r["msg"]["value"]) for r in recs
                   if r["topic"] == "/railvib/alarms"]
    off_alarms = [(a["severity"], a["standard"], a["value"]) for a in offline["alarms"]]
    assert len(live_alarms) == len(off_alarms)
    for (s1, std1, v1), (s2, std2, v2) in zip(sorted(live_alarms), sorted(off_alarms)):
        assert (s1, std1) == (s2, std2) and v1 == pytest.approx(v2, rel=1e-9)


def _rosbags_bag(path, storage):
    """A bag written by rosbags' own writer (not by railvib), with VibrationChunk messages."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    from railvib.io.msg_schema import message_definition_text
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(get_types_from_msg(message_definition_text("railvib_msgs/msg/VibrationChunk"),
                                   "railvib_msgs/msg/VibrationChunk"))
    Chunk = ts.types["railvib_msgs/msg/VibrationChunk"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conn = w.add_connection("/railvib/sensors/ext1", "railvib_msgs/msg/VibrationChunk", typestore=ts)
        for k in range(40):
            m = Chunk(header=Header(stamp=Time(sec=100 + k // 20, nanosec=(k % 20) * 50_000_000), frame_id="foundation"),
                      sensor_id="ext1", kind=0, quantity="velocity", unit="m/s", axes=["z"], sample_rate=1024.0,
                      sequence=k, run_id=5, samples_per_axis=51, samples=np.full(51, k * 1e-4, dtype=np.float32), flags=0,
                      gap_samples=0)
            w.write(conn, 1_000_000_000 * 100 + k * 50_000_000, ts.serialize_cdr(m, conn.msgtype))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bag_written_by_rosbags_plays(ros_env, tmp_path, storage):
    bag = tmp_path / f"ext_{storage}"
    _rosbags_bag(bag, storage)
    sub = start(["-m", "nodes.echo", "/railvib/sensors/ext1", "--count", "40", "--timeout", "90"], ros_env)
    # railvib play waits (up to --wait-subscribers) for the echo to subscribe
    play = subprocess.run([sys.executable, "-m", "railvib.cli", "play", str(bag), "--rate", "4",
                           "--wait-subscribers", "60"], env=ros_env, cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert play.returncode == 0, play.stderr
    out, _ = sub.communicate(timeout=60)
    msgs = [json.loads(x)["msg"] for x in out.splitlines()]
    assert [m["sequence"] for m in msgs] == list(range(40))
    assert msgs[7]["samples"][0] == pytest.approx(7e-4, rel=1e-6)


def test_disk_full_raises_alarm_and_keeps_what_was_written(ros_env, tmp_path):
    def limit():  # a file-size limit: writes fail with EFBIG like a full disk (SIGXFSZ ignored)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))
    bags = tmp_path / "bags"
    sub, seen = echo_to_file(ros_env, tmp_path / "alarms.jsonl", "/railvib/alarms")
    recorder = watch(node("nodes.recorder", ros_env, preexec_fn=limit, campaign="full", bags_dir=str(bags))).proc
    t, v = burst(2048.0, 8.0, 1e-4)
    rec = write_csv(tmp_path / "rec.csv", t, {"z": v})
    sens = sensors_yaml(tmp_path / "s.yaml", rec, sensor_id="geo1", pace="realtime")
    recorder.output.wait_line("recording to ")                    # its bag is open
    drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
    drv.wait(60)
    # the recorder's alarm (transient local) reaches the echo
    try:
        wait_for(lambda: [m for m in seen.messages("/railvib/alarms") if m["standard"] == "railvib recorder"],
                 what="the recorder's alarm", alive=(recorder,))
    except AssertionError:
        pass   # asserted below, with the recorder's output
    rec_out, rec_err = stop(recorder)
    stop(sub)
    alarms = seen.messages("/railvib/alarms")
    assert any(a["standard"] == "railvib recorder" and "EFBIG" in a["text"] for a in alarms), rec_err
    bag = next((bags / "full").iterdir())
    md = yaml.safe_load((bag / "metadata.yaml").read_text())  # the last metadata written before the failure
    assert md["rosbag2_bagfile_information"]["message_count"] > 0
    rep = recover(bag)
    assert rep["messages"] > 0


def test_bad_bags_say_what_is_wrong_and_read_what_they_can(tmp_path, ros_env):
    bag = tmp_path / "ext"
    _rosbags_bag(bag, "mcap")
    (bag / "metadata.yaml").unlink()
    info = bag_info(bag)
    assert any("metadata.yaml: missing" in p for p in info.problems)
    assert info.topics["/railvib/sensors/ext1"].count == 40
    # rosbags writes one chunk: cut in its middle, nothing is readable, and that is said
    f = next(bag.glob("*.mcap"))
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    info = bag_info(bag)
    assert any("damaged" in p for p in info.problems) and info.message_count == 0
    # a bag of railvib's writer (a chunk per sync) cut in the middle: the complete chunks stay readable
    from railvib.io.bag_writer import BagWriter
    w = BagWriter(tmp_path / "cut", chunk_bytes=1 << 20)
    w.add_topic("/railvib/alarms", "railvib_msgs/msg/VibrationAlarm", [])
    for k in range(40):
        w.write("/railvib/alarms", bytes(200), 10**9 * k)
        if k % 10 == 9:
            w.sync()
    w.close()
    f = next((tmp_path / "cut").glob("*.mcap"))
    data = f.read_bytes()
    from mcap.reader import make_reader
    with open(f, "rb") as fh:
        idx = make_reader(fh).get_summary().chunk_indexes
    cut = idx[2].chunk_start_offset + idx[2].chunk_length // 2   # in the middle of the third chunk
    f.write_bytes(data[:cut])
    info = bag_info(tmp_path / "cut")
    assert any("damaged" in p for p in info.problems)
    assert info.topics["/railvib/alarms"].count == 20
    assert recover(tmp_path / "cut")["messages"] == 20
    assert bag_info(tmp_path / "cut").problems == []
    with pytest.raises(BagError, match="not a bag directory"):
        bag_info(tmp_path / "nothing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="no .mcap or .db3"):
        bag_info(empty)
    out = subprocess.run([sys.executable, "-m", "railvib.cli", "bag", "info", str(empty)], capture_output=True,
                         text=True, cwd=ROOT)
    assert out.returncode == 2 and "no .mcap or .db3" in out.stderr




def test_bag_writer_splits_by_size_and_by_duration(tmp_path):
    from railvib.io.bag_writer import BagWriter
    from rosbags.rosbag2 import Reader
    w = BagWriter(tmp_path / "by_size", split_bytes=20_000, chunk_bytes=4_000)
    w.add_topic("/railvib/alarms", "railvib_msgs/msg/VibrationAlarm", [])
    for k in range(200):
        w.write("/railvib/alarms", os.urandom(300), 10**8 * k)  # incompressible
        if k % 20 == 19:
            w.sync()
    w.close()
    files = sorted((tmp_path / "by_size").glob("*.mcap"))
    assert len(files) > 1
    with Reader(tmp_path / "by_size") as r:
        assert sum(1 for _ in r.messages()) == 200
    w = BagWriter(tmp_path / "by_time", split_s=5.0)
    w.add_topic("/railvib/alarms", "railvib_msgs/msg/VibrationAlarm", [])
    for k in range(30):
        w.write("/railvib/alarms", bytes(50), 10**9 * k)  # one per second for 30 s
    w.close()
    assert len(list((tmp_path / "by_time").glob("*.mcap"))) == 6
    info = bag_info(tmp_path / "by_time")
    assert info.message_count == 30 and info.duration_s == pytest.approx(29.0)


def test_play_start_offset_and_topic_filter(ros_env, tmp_path):
    bag = tmp_path / "ext"
    _rosbags_bag(bag, "mcap")       # 40 chunks, 50 ms apart (log time)
    sub = start(["-m", "nodes.echo", "/railvib/sensors/ext1", "--count", "20", "--timeout", "90"], ros_env)
    play = subprocess.run([sys.executable, "-m", "railvib.cli", "play", str(bag), "--fast", "--start-offset", "1.0",
                           "--topics", "/railvib/sensors/ext1", "--wait-subscribers", "60"], env=ros_env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert play.returncode == 0 and "20 messages published" in play.stderr, play.stderr
    out, _ = sub.communicate(timeout=60)
    assert [json.loads(x)["msg"]["sequence"] for x in out.splitlines()] == list(range(20, 40))
    bad = subprocess.run([sys.executable, "-m", "railvib.cli", "play", str(bag), "--topics", "/nope"], env=ros_env,
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "not in the bag" in bad.stderr
