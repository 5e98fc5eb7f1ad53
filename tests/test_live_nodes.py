"""The real nodes as separate processes over DDS: alarms once, late subscribers, UDP and serial."""
import json
import os
import socket
import time

import numpy as np
import pytest

from tests.conftest import start, stop
from tests.helpers.records import burst, sensors_yaml, write_csv
from tests.helpers.waits import EchoFile, echo_to_file, wait_for, watch


def node(module, env, **params):
    args = ["-m", module, "--ros-args"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return start(args, env)


def echo(env, *topics, timeout=30, count=0):
    return start(["-m", "nodes.echo", *topics, "--timeout", str(timeout), "--count", str(count)], env)


def records(out):
    return [json.loads(x) for x in out.splitlines() if x.strip()]


def wait_finished(proc, timeout):
    try:
        proc.wait(timeout)
    except Exception:
        pass


@pytest.mark.parametrize("peak_mm_s, alarms_expected", [(8.0, 1), (3.0, 0)])
def test_file_replay_through_nodes_gives_one_alarm_and_one_clear(ros_env, tmp_path, peak_mm_s, alarms_expected):
    t, v = burst(1024.0, 14.0, peak_mm_s * 1e-3, f_hz=8.0, at_s=6.0)
    rec = write_csv(tmp_path / "rec.csv", t, {"z": v})
    sens = sensors_yaml(tmp_path / "s.yaml", rec, sensor_id="geo1", pace="realtime")
    diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
    comp = node("nodes.comparator", ros_env, line=2, location="foundation")
    early = echo(ros_env, "/railvib/alarms", timeout=90)
    seen.wait_status("railvib comparator", alive=(comp,))     # up: it subscribes within 1 s of the topic
    drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
    wait_finished(drv, 60)
    # the comparator has judged every chunk it got: nothing came for 1 s
    seen.wait_status("railvib comparator: sensor geo1", lambda _l, _m, v: float(v["silent_s"]) >= 1.0,
                     after=seen.mark(), alive=(comp,))
    stop(diag)
    # a subscriber that joins after everything happened still gets the alarms (transient local)
    late = echo(ros_env, "/railvib/alarms", timeout=6)
    late_out, _ = late.communicate(timeout=30)
    early_out, _ = stop(early)
    stop(comp)
    d_out, d_err = drv.communicate()
    assert drv.returncode == 0, d_err
    for out in (early_out, late_out):
        d3 = [r["msg"] for r in records(out) if r["msg"]["standard"] == "DIN 4150-3"]
        sev = [m["severity"] for m in d3]
        assert sev.count(2) == alarms_expected, sev
        assert sev.count(3) == alarms_expected, sev
    if alarms_expected:
        alarm = next(r["msg"] for r in records(late_out) if r["msg"]["severity"] == 2)
        assert alarm["sensor_id"] == "geo1" and alarm["axis"] == "z"
        assert alarm["limit"] == pytest.approx(5e-3) and alarm["value"] > 5e-3
        # stamp = the first sample above the limit on the file's clock (epoch 0 + file time)
        first = t[np.argmax(np.abs(v) > 5e-3)]
        stamp = alarm["header"]["stamp"]["sec"] + alarm["header"]["stamp"]["nanosec"] * 1e-9
        assert stamp == pytest.approx(first, abs=1e-3)


def _free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _wait_udp_bound(port, timeout=30.0):
    """Wait until some process has bound UDP ``port`` (the driver is up)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        with open("/proc/net/udp") as fh:
            if any(line.split()[1].endswith(f":{port:04X}") for line in fh.readlines()[1:]):
                return
        time.sleep(0.1)
    raise AssertionError(f"nothing bound UDP port {port}")


def test_udp_backend_fed_by_a_shake_sender_on_loopback(ros_env, tmp_path):
    port = _free_udp_port()
    counts_per_m_s = 3.6e8
    sens = tmp_path / "udp.yaml"
    sens.write_text(f"""device: shake
chunk_s: 0.25
backend: {{type: udp, host: 127.0.0.1, port: {port}, sample_rate_hz: 100}}
sensors:
  - id: shake1
    kind: geophone
    axes: [{{axis: z, channel: EHZ, calibration: {{input: geophone, volts_per_count: 1.0, sensitivity: {counts_per_m_s}}}}}]
""")
    chunks_file = tmp_path / "chunks.jsonl"
    with open(chunks_file, "w") as fh:
        sub = start(["-m", "nodes.echo", "/railvib/sensors/shake1", "--timeout", "40"], ros_env, stdout=fh)
    diag_file = tmp_path / "diag.jsonl"
    with open(diag_file, "w") as fh:   # a file, so the test can wait for the device's status
        diag = start(["-m", "nodes.echo", "/diagnostics", "--timeout", "60"], ros_env, stdout=fh)
    drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
    _wait_udp_bound(port)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = 1765620000.0
    sent, lost = {}, 30
    # a Shake streams one datagram per 0.25 s; keep going until the subscriber has 6 chunks after the gap
    for k in range(120):
        counts = (1000 * np.sin(np.arange(25 * k, 25 * (k + 1)) * 0.3)).astype(int)
        sent[k] = counts
        if k != lost:  # datagram 30 is lost on the network: a gap of 25 samples
            tx.sendto(("{'EHZ', %.3f, %s}" % (t0 + 0.25 * k, ", ".join(map(str, counts)))).encode(),
                      ("127.0.0.1", port))
        if k == 3:
            tx.sendto(b"{'EHZ', garbage}", ("127.0.0.1", port))
            tx.sendto(b"{'XYZ', 1.0, 5}", ("127.0.0.1", port))
        time.sleep(0.25)
        if k > lost + 6 and len(chunks_file.read_text().splitlines()) >= 8:
            break
    t_last = time.time()
    # the sensor falls silent after the last datagram: wait for its ERROR (asserted within 2 s below)
    seen = EchoFile(diag_file)
    wait_for(lambda: time.time() - t_last > 6.0 or any(
        s["name"] == "railvib sensor shake1" and s["level"] == 2 and "silent" in s["message"]
        for r in seen.read() if r["topic"] == "/diagnostics" and r["t_rx"] > t_last for s in r["msg"]["status"]),
        what="the silent sensor's ERROR")
    stop(sub)
    stop(drv)
    stop(diag)
    d_out = diag_file.read_text()
    chunks = [r["msg"] for r in records(chunks_file.read_text())]
    assert len(chunks) >= 8
    for c in chunks:
        seq = c["sequence"]
        k = seq if seq < lost else seq + 1   # chunk numbers run on across the gap
        stamp = c["header"]["stamp"]["sec"] + c["header"]["stamp"]["nanosec"] * 1e-9
        assert c["sample_rate"] == 100.0 and c["samples_per_axis"] == 25
        assert stamp == pytest.approx(t0 + 0.25 * k, abs=1e-6)
        assert np.allclose(c["samples"], sent[k] / counts_per_m_s, rtol=1e-6)
        assert bool(c["flags"] & 1) == (k == lost + 1)
    gap = next(c for c in chunks if c["flags"] & 1)
    assert gap["gap_samples"] == 25
    dev = [s for r in records(d_out) for s in r["msg"]["status"] if s["name"] == "railvib device shake"]
    vals = {kv["key"]: kv["value"] for kv in dev[-1]["values"]}
    assert vals["malformed"] == "1" and vals["unknown_channel"] == "1"
    # the sensor fell silent after the last datagram: an ERROR within 2 s
    silent = [r for r in records(d_out) for s in r["msg"]["status"]
              if s["name"] == "railvib sensor shake1" and s["level"] == 2 and "silent" in s["message"]
              and r["t_rx"] > t_last]
    assert silent and silent[0]["t_rx"] - t_last <= 2.0


def test_serial_backend_through_a_pseudo_terminal(ros_env, tmp_path):
    from railvib.acquisition.backends.serial_line import data_line, header_line
    master, slave = os.openpty()
    sens = tmp_path / "ser.yaml"
    sens.write_text(f"""device: adc
chunk_s: 0.05
backend: {{type: serial, port: {os.ttyname(slave)}, baud: 921600}}
sensors:
  - id: adc1
    kind: geophone
    axes:
      - {{axis: z, channel: ch0, calibration: {{input: geophone, volts_per_count: 1.0e-6, sensitivity: 28.8, full_scale_counts: 8000}}}}
      - {{axis: x, channel: ch1, calibration: {{input: geophone, volts_per_count: 1.0e-6, sensitivity: 28.8}}}}
""")
    chunks_file = tmp_path / "chunks.jsonl"
    with open(chunks_file, "w") as fh:
        sub = start(["-m", "nodes.echo", "/railvib/sensors/adc1", "--timeout", "40"], ros_env, stdout=fh)
    diag_file = tmp_path / "diag.jsonl"
    with open(diag_file, "w") as fh:   # a file, so the test can wait for the device's status
        diag = start(["-m", "nodes.echo", "/diagnostics", "--timeout", "60"], ros_env, stdout=fh)
    drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
    fs, t0 = 1000.0, 1765620000.0
    from railvib.acquisition.backends.serial_line import frame
    os.write(master, frame("RVD,0,1,5,5").encode())  # data before any header: dropped
    blocks = {}
    for k in range(400):  # a 1 kHz ADC sending 50-sample blocks, paced like the device
        c = np.vstack([np.arange(50) + 100 * k, -np.arange(50) - k]).astype(int) % 7000
        if k % 10 == 5:
            c[0, 10] = 9000  # clipped
        blocks[k] = c
        if k % 20 == 0:  # the device repeats its header every second
            os.write(master, header_line(fs, t0, ["ch0", "ch1"]).encode())
        os.write(master, data_line(50 * k, c).encode())
        if k == 1:
            os.write(master, b"$RVD,1,1,5*00\n")  # bad checksum
        time.sleep(0.05)
        if k > 20 and len(chunks_file.read_text().splitlines()) >= 12:
            break
    t_end = time.monotonic() + 20.0    # the device status comes once a second; a loaded machine is slow
    while time.monotonic() < t_end and diag_file.read_text().count('"railvib device adc"') < 2:
        time.sleep(0.25)
    stop(sub)
    stop(drv)
    stop(diag)
    d_out = diag_file.read_text()
    os.close(master)
    os.close(slave)
    chunks = [r["msg"] for r in records(chunks_file.read_text())]
    assert len(chunks) >= 12 and chunks[0]["axes"] == ["z", "x"]
    for c in chunks:
        k = c["sequence"]
        got = np.array(c["samples"]).reshape(2, 50)
        assert np.allclose(got, blocks[k] * 1e-6 / 28.8, rtol=1e-6)
        assert bool(c["flags"] & 2) == (k % 10 == 5)   # FLAG_CLIPPED
        stamp = c["header"]["stamp"]["sec"] + c["header"]["stamp"]["nanosec"] * 1e-9
        assert stamp == pytest.approx(t0 + 0.05 * k, abs=1e-6)
    dev = [s for r in records(d_out) for s in r["msg"]["status"] if s["name"] == "railvib device adc"]
    vals = {kv["key"]: kv["value"] for kv in dev[-1]["values"]}
    assert vals["malformed"] == "1" and int(vals["before_header"]) >= 1


def test_example_alarm_subscriber_prints_schema_valid_json(ros_env, tmp_path):
    """examples/alarm_subscriber.py, started after the alarms were raised, prints them as JSON lines
    that validate against msgs_json/."""
    import jsonschema
    from tests.conftest import ROOT
    pub = start(["tests/helpers/publish_examples.py", str(tmp_path / "sent.json"), "7", "30"], ros_env)
    # publish_examples waits for a subscriber on every topic: give it one on each, then let it publish
    others = echo(ros_env, "/railvib/sensors/geo_1", "/railvib/forces", "/railvib/metrics", "/railvib/passages",
                  "/diagnostics", "/clock", "/railvib/alarms", "/railvib/assessment", "/railvib/preview/geo_1",
                  timeout=20, count=9)
    others.communicate(timeout=60)
    out_file = tmp_path / "alarms.jsonl"
    with open(out_file, "w") as fh:
        sub = start(["examples/alarm_subscriber.py"], ros_env, stdout=fh)
    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and not out_file.read_text().strip():
        time.sleep(0.2)   # the publisher keeps its transient-local history for 30 s
    _, err = stop(sub)
    stop(pub)
    out = out_file.read_text()
    schema = json.loads((ROOT / "msgs_json" / "railvib_msgs.VibrationAlarm.schema.json").read_text())
    lines = [json.loads(x) for x in out.splitlines()]
    assert lines, err
    sent = json.loads((tmp_path / "sent.json").read_text())["/railvib/alarms"]["msg"]
    assert lines[0] == sent
    for doc in lines:
        jsonschema.validate(doc, schema)


def test_comparator_publishes_periods_intervals_preview_din45672_and_writes_a_snapshot(ros_env, tmp_path):
    """A 75 s record stamped from 21:59:30 UTC, an 8 mm/s 8 Hz burst at 40-42 s, played from a bag as fast
    as possible (railvib play waits for the comparator) through the real comparator (interval_s 5,
    snapshots 2 s before / 3 s after the alarm): the first 30 s cycle is in the day, the next one in
    the night, so the day period ends and its verdict reaches a subscriber that joins late (transient
    local); interval records every 5 s; previews of the chunks (volatile: not necessarily all); the passage carries its DIN 45672-2
    values; the snapshot bag holds exactly the 5 s window around the alarm."""
    import datetime as dt
    import subprocess
    import sys
    from mcap_ros2.reader import read_ros2_messages
    from rclpy.serialization import serialize_message
    from railvib_msgs.msg import VibrationChunk
    from nodes import qos
    from nodes.ros_util import to_stamp
    from railvib.io.bag_writer import BagWriter, qos_to_dict
    from tests.conftest import ROOT
    fs, chunk_s = 1024.0, 0.25
    t = np.arange(int(75 * fs)) / fs
    v = 8e-3 * np.sin(2 * np.pi * 8.0 * t) * ((t >= 40) & (t < 42))
    epoch = dt.datetime(2026, 6, 1, 21, 59, 30, tzinfo=dt.timezone.utc).timestamp()
    w = BagWriter(tmp_path / "in")
    w.add_topic("/railvib/sensors/geo1", "railvib_msgs/msg/VibrationChunk", [qos_to_dict(qos.SENSOR)])
    for k in range(300):
        m = VibrationChunk(sensor_id="geo1", axes=["z"], sample_rate=fs, sequence=k, run_id=3, samples_per_axis=256,
                           quantity="velocity", unit="m/s", samples=v[k * 256:(k + 1) * 256].astype(np.float32).tolist())
        m.header.stamp, m.header.frame_id = to_stamp(epoch + k * chunk_s), "foundation"
        w.write("/railvib/sensors/geo1", serialize_message(m), int(round((epoch + k * chunk_s) * 1e9)))
    w.close()
    v = v.astype(np.float32).astype(float)
    snaps = tmp_path / "snaps"
    comp = watch(node("nodes.comparator", ros_env, interval_s=5.0, snapshot_pre_s=2.0, snapshot_post_s=3.0,
                      snapshot_on="alarm", snapshots_dir=str(snaps), campaign="t", estimate_speed="false",
                      sensors="['geo1']")).proc
    # echo ends by itself (count or timeout), so its output is complete
    sub = echo(ros_env, "/railvib/intervals", "/railvib/passages", timeout=60, count=16)
    # the previews are volatile: their echo must subscribe before the play; it does once it has seen
    # the comparator's preview publisher (offered at its start), and says so
    pv_proc, pv_file = echo_to_file(ros_env, tmp_path / "pv.jsonl", "/railvib/preview/geo1")
    watch(pv_proc).wait_line("/railvib/preview/geo1: railvib_msgs/msg/VibrationPreview")
    comp.output.wait_line("subscribed to /railvib/sensors/geo1")
    # railvib play waits (up to --wait-subscribers) for the comparator to match before the first chunk
    play = subprocess.run([sys.executable, "-m", "railvib.cli", "play", str(tmp_path / "in"), "--rate", "10",
                           "--wait-subscribers", "60"], env=ros_env, cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert play.returncode == 0, play.stderr
    out, e_err = sub.communicate(timeout=90)                   # the last interval: every chunk judged
    late = echo(ros_env, "/railvib/assessment", timeout=8)    # joins after the day period ended
    # the preview of the last chunk (75 s), or of every chunk; some may be dropped (volatile, depth 10)
    last_pv = lambda m: m["header"]["stamp"]["sec"] + m["header"]["stamp"]["nanosec"] * 1e-9 - epoch   # noqa: E731
    try:
        wait_for(lambda: (lambda ms: len(ms) >= 300 or any(abs(last_pv(m) - 75.0) < 1e-3 for m in ms))(
            pv_file.messages("/railvib/preview/geo1")), timeout=20, what="the last chunk's preview")
    except AssertionError:
        pass   # that one was dropped: the checks below take those that came
    stop(pv_proc)
    late_out, _ = late.communicate(timeout=30)
    _, c_err = stop(comp)
    recs = records(out)
    pv = pv_file.messages("/railvib/preview/geo1")
    assert len(pv) > 100, e_err[-2000:]   # volatile, depth 10: under load some are dropped
    assert pv[0]["axes"] == ["z"] and pv[0]["interval_s"] == pytest.approx(chunk_s, rel=1e-6)
    for m in pv:   # each preview: the peak and last sample of the chunk ending at its stamp
        t_end = m["header"]["stamp"]["sec"] + m["header"]["stamp"]["nanosec"] * 1e-9 - epoch
        i1 = int(round(t_end * fs))
        assert i1 % 256 == 0
        assert m["peak_m_s"][0] == pytest.approx(np.max(np.abs(v[i1 - 256:i1])), rel=1e-6)
        assert m["v_m_s"][0] == pytest.approx(v[i1 - 1], rel=1e-6)
    periods = [r["msg"] for r in records(late_out)]
    assert len(periods) == 1, c_err[-2000:]
    p = periods[0]
    assert (p["period"], p["date"], p["complete"], p["axes"]) == ("day", "2026-06-01", True, ["z"])
    assert p["coverage"] == pytest.approx(30.0 / (16 * 3600))
    assert p["end"]["sec"] == int(dt.datetime(2026, 6, 1, 22, tzinfo=dt.timezone.utc).timestamp())
    t_pvs = [m["header"]["stamp"]["sec"] - epoch for m in pv]
    iv = [r["msg"] for r in recs if r["topic"] == "/railvib/intervals"]
    starts = np.array([m["interval_start"]["sec"] + m["interval_start"]["nanosec"] * 1e-9 - epoch for m in iv])
    # every 5 s from the first chunk the comparator saw (the very first ones may precede its match)
    assert 0 <= starts[0] < 10 and np.allclose(np.diff(starts), 5.0), (starts, c_err[-300:])
    assert len(starts) == int((75.0 - starts[0]) // 5.0 + 1e-9)
    j = int(np.flatnonzero((starts <= 40.5) & (starts + 5 > 40.5))[0])
    a = iv[j]["axes"][0]
    assert a["ppv"] == pytest.approx(np.max(np.abs(v[(t >= starts[j]) & (t < starts[j] + 5)])), rel=1e-6)
    assert a["dominant_frequency"] == pytest.approx(8.0, rel=0.02) and iv[0]["axes"][0]["ppv"] == 0.0
    pe = [r["msg"] for r in recs if r["topic"] == "/railvib/passages"]
    assert len(pe) == 1
    s = pe[0]["sensors"][0]
    assert s["din45672_2_evaluated"] and s["din45672_2_range"] == "railway" and len(s["third_octave_hz"]) == 20
    # T2: v_F (τ = 0.125 s) reaches a quarter of its maximum τ·ln(16/15) after the burst starts and falls
    # below it 2τ·ln 4 after it ends; the burst's energy (A²/2 · 2 s) spread over T2 gives its r.m.s.
    t2 = 2.0 + 2 * 0.125 * np.log(4) - 0.125 * np.log(16 / 15)
    assert s["t2"] == pytest.approx(t2, abs=0.03)
    assert s["rms_t2"] == pytest.approx(8e-3 / np.sqrt(2) * np.sqrt(2.0 / t2), rel=0.03)
    bags = sorted(snaps.iterdir())
    assert len(bags) == 1
    msgs = [m.ros_msg for f in bags[0].glob("*.mcap") for m in read_ros2_messages(str(f))]
    assert sum(m.samples_per_axis for m in msgs) == int(5.0 * fs)
    t_first = msgs[0].header.stamp.sec + msgs[0].header.stamp.nanosec * 1e-9 - epoch
    assert 37.9 < t_first < 40.0     # 2 s before the first sample above 5 mm/s
