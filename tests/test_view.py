"""railvib view: the WebSocket framing (RFC 6455), the state model (messages in, JSON out), the token
and host checks, the server over a real socket, and the page in headless Chromium against live nodes."""
import base64
import hashlib
import json
import math
import os
import shutil
import socket
import struct
import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from railvib.view import websocket as ws
from railvib.view.server import ViewServer, check_listen, host_ok, origin_ok, parse_request, token_ok
from railvib.view.state import ViewState

# ------------------------------------------------------------------------------------------------
# WebSocket framing


def test_accept_key_of_rfc6455_worked_example():
    # RFC 6455 section 1.3: this key gives this accept value ("...kYGzzh...": the RFC's text; openssl
    # sha1 | base64 gives the same)
    assert ws.accept_key("dGhlIHNhbXBsZSBub25jZQ==") == "s3pPLMBiTxaQ9kYGzzhZRbK+xOo="
    # and independently: base64(sha1(key + GUID))
    key = base64.b64encode(b"0123456789abcdef").decode()
    guid = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
    assert ws.accept_key(key) == base64.b64encode(hashlib.sha1((key + guid).encode()).digest()).decode()
    assert ws.valid_key(key) and not ws.valid_key("abc") and not ws.valid_key("not base64 at all!!")


@pytest.mark.parametrize("n,header", [(0, b"\x81\x00"), (125, b"\x81\x7d"), (126, b"\x81\x7e\x00\x7e"),
                                      (65535, b"\x81\x7e\xff\xff"), (65536, b"\x81\x7f" + (65536).to_bytes(8, "big"))])
def test_server_frame_header_lengths(n, header):
    # RFC 6455 5.2: 7-bit length, 126 + 16-bit, 127 + 64-bit; FIN + text = 0x81, unmasked
    frame = ws.encode_frame(b"a" * n)
    assert frame[:len(header)] == header and len(frame) == len(header) + n


def test_rfc6455_masked_hello_example():
    # RFC 6455 5.7: a masked "Hello" from a client
    frame = bytes([0x81, 0x85, 0x37, 0xfa, 0x21, 0x3d, 0x7f, 0x9f, 0x4d, 0x51, 0x58])
    assert ws.MessageReader().feed(frame) == [(ws.OP_TEXT, "Hello")]
    assert ws.mask_frame(b"Hello", mask=bytes([0x37, 0xfa, 0x21, 0x3d])) == frame
    # and the fragmented unmasked example, as a masked client would send it
    two = ws.mask_frame(b"Hel", fin=False) + ws.mask_frame(b"lo", opcode=ws.OP_CONT)
    assert ws.MessageReader().feed(two) == [(ws.OP_TEXT, "Hello")]


def test_ping_in_a_fragmented_message_and_close():
    rd = ws.MessageReader()
    data = (ws.mask_frame(b"ab", fin=False) + ws.mask_frame(b"p", opcode=ws.OP_PING)
            + ws.mask_frame(b"c", opcode=ws.OP_CONT) + ws.mask_frame(struct.pack(">H", 1000), opcode=ws.OP_CLOSE))
    out = rd.feed(data)
    assert out == [(ws.OP_PING, b"p"), (ws.OP_TEXT, "abc"), (ws.OP_CLOSE, b"\x03\xe8")]
    assert ws.close_code(out[-1][1]) == 1000


@pytest.mark.parametrize("data,code", [
    (ws.encode_frame(b"x"), ws.CLOSE_PROTOCOL),                                  # not masked
    (ws.mask_frame(b"x", opcode=ws.OP_BINARY), ws.CLOSE_UNSUPPORTED),            # binary
    (bytes([0xC1, 0x80]) + b"\0\0\0\0", ws.CLOSE_PROTOCOL),                      # RSV1
    (bytes([0x83, 0x80]) + b"\0\0\0\0", ws.CLOSE_PROTOCOL),                      # opcode 3
    (ws.mask_frame(b"p" * 126, opcode=ws.OP_PING), ws.CLOSE_PROTOCOL),           # control > 125
    (ws.mask_frame(b"p", opcode=ws.OP_PING, fin=False), ws.CLOSE_PROTOCOL),      # fragmented control
    (ws.mask_frame(b"x", opcode=ws.OP_CONT), ws.CLOSE_PROTOCOL),                 # continuation first
    (ws.mask_frame(b"a", fin=False) + ws.mask_frame(b"b"), ws.CLOSE_PROTOCOL),   # new text inside one
    (ws.mask_frame(b"\xff\xfe"), ws.CLOSE_BAD_DATA),                             # not UTF-8
    (ws.mask_frame(b"a" * (ws.MAX_MESSAGE + 1)), ws.CLOSE_TOO_BIG),
])
def test_protocol_violations_are_refused_with_their_close_code(data, code):
    with pytest.raises(ws.ProtocolError) as exc:
        ws.MessageReader().feed(data)
    assert exc.value.code == code


@settings(deadline=None, max_examples=60)
@given(st.lists(st.text(max_size=300), min_size=1, max_size=5), st.data())
def test_any_texts_split_anywhere_come_back_whole(texts, data):
    stream = b"".join(ws.mask_frame(t.encode("utf-8"), mask=os.urandom(4)) for t in texts)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    rd, out, last = ws.MessageReader(), [], 0
    for c in cuts + [len(stream)]:
        out += rd.feed(stream[last:c])
        last = c
    assert out == [(ws.OP_TEXT, t) for t in texts]


@settings(deadline=None, max_examples=400, database=None)
@given(st.binary(max_size=300))
def test_fuzz_reader_raises_only_protocol_errors(data):
    """Random client bytes (alone, and after the start of a fragmented message): messages or
    ProtocolError, never another exception."""
    for prefix in (b"", ws.mask_frame(b"ok", fin=False)):
        try:
            for op, _ in ws.MessageReader().feed(prefix + data):
                assert op in (ws.OP_TEXT, ws.OP_PING, ws.OP_PONG, ws.OP_CLOSE)
        except ws.ProtocolError:
            pass


@settings(deadline=None, max_examples=300, database=None)
@given(st.binary(max_size=300))
def test_fuzz_request_parser_raises_only_value_errors(data):
    try:
        method, target, headers = parse_request(data)
        assert isinstance(headers, dict)
    except ValueError:
        pass


# ------------------------------------------------------------------------------------------------
# the state model


def _t(s):
    return {"sec": int(math.floor(s)), "nanosec": int(round((s - math.floor(s)) * 1e9))}


def metrics(sid, t, ppv, kb_fmax, axis="z", limit=5e-3):
    ax = {"axis": axis, "kb_f": kb_fmax / 2, "kb_fmax": kb_fmax, "kb_ftm": None, "ppv": ppv,
          "dominant_frequency": 12.0, "frequency_method": "zero_crossings", "vdb_max": 70.0,
          "ppv_limit": limit, "a_u": 0.15, "a_o": 3.0, "a_r": 0.07, "compared_passages": 0,
          "ppv_error_db_mean": None, "ppv_error_db_std": None}
    return {"header": {"stamp": _t(t), "frame_id": ""}, "sensor_id": sid, "interval_start": _t(t - 1),
            "din4150_3_class": "line 2, foundation, short-term", "din4150_2_class": "residential, day, surface tram",
            "axes": [ax]}


def preview(sid, t, v, peak, kb):
    return {"header": {"stamp": _t(t), "frame_id": "loc1"}, "sensor_id": sid, "axes": ["z"], "interval_s": 0.05,
            "peak_m_s": [peak], "v_m_s": [v], "kb_f": [kb]}


def alarm(severity, episode, t, value=6e-3, source=0, sid="geo1"):
    return {"header": {"stamp": _t(t), "frame_id": ""}, "severity": severity, "source": source,
            "episode_id": episode, "standard": "DIN 4150-3", "clause": "line 2, foundation, short-term",
            "sensor_id": sid, "axis": "z", "quantity": "ppv", "value": value, "limit": 5e-3, "frequency": 12.0,
            "passage_id": "", "text": "PPV 6 mm/s above 5 mm/s"}


def diag(node, *statuses):
    return {"header": {"stamp": _t(0), "frame_id": node},
            "status": [{"level": lvl, "name": name, "message": msg, "hardware_id": hw,
                        "values": [{"key": k, "value": v} for k, v in values.items()]}
                       for name, lvl, msg, hw, values in statuses]}


def test_metrics_and_preview_in_snapshot_and_updates_out():
    clock = [1000.0]
    s = ViewState(history_s=10, waveform_s=2, clock=lambda: clock[0])
    for k in range(15):
        s.on_metrics(metrics("geo1", 100.0 + k, ppv=1e-3 * k, kb_fmax=0.01 * k))
    for k in range(100):   # 20 Hz for 5 s
        s.on_preview(preview("geo1", 110.0 + k * 0.05, v=1e-4 * k, peak=2e-4 * k, kb=0.001 * k))
    clock[0] += 4.0
    snap = json.loads(json.dumps(s.snapshot(), allow_nan=False))
    assert snap["type"] == "snapshot" and snap["sensors"]["geo1"]["axes"] == ["z"]
    assert snap["sensors"]["geo1"]["age_s"] == 4.0   # nothing received for 4 s: the page says so
    assert snap["sensors"]["geo1"]["location"] == "loc1"
    m = snap["metrics"]
    # 10 s of history kept: stamps 104..114 (the newest is 114)
    assert [e["t"] for e in m] == [100.0 + k for k in range(4, 15)]
    assert m[-1]["axes"]["z"]["ppv"] == pytest.approx(14e-3) and m[-1]["axes"]["z"]["kb_ftm"] is None
    assert m[-1]["axes"]["z"]["ppv_limit"] == 5e-3 and m[-1]["axes"]["z"]["a_u"] == 0.15
    p = snap["preview"]
    assert len(p) == 41 and p[-1]["v"] == [pytest.approx(99e-4)] and p[-1]["kb_f"] == [pytest.approx(0.099)]
    upd = s.take_update()   # everything since the start is new
    assert len(upd["metrics"]) == 15 and len(upd["preview"]) == 100 and upd["lag_s"] == 4.0
    s.on_metrics(metrics("geo1", 115.0, ppv=2e-3, kb_fmax=0.2))
    clock[0] += 0.25
    upd = s.take_update()
    assert [e["t"] for e in upd["metrics"]] == [115.0] and upd["preview"] == [] and upd["lag_s"] == 0.25
    assert upd["metrics"][0]["n"] > max(e["n"] for e in p)  # the page drops what it has by n
    assert s.take_update()["metrics"] == [] and s.take_update()["lag_s"] is None


def test_alarm_episode_is_one_row_acknowledged_and_kept():
    s = ViewState(clock=lambda: 50.0)
    s.on_alarm(alarm(1, 7, 10.0, value=4.5e-3))
    s.on_alarm(alarm(2, 7, 10.5))
    s.on_alarm(alarm(2, 7, 10.5))              # the transient-local history again: counted once
    s.on_alarm(alarm(2, 7, 10.5, source=1))    # the same episode id from the simulator: its own row
    rows = s.snapshot()["alarms"]
    assert len(rows) == 2
    row = rows[0]
    assert row["severity"] == "ALARM" and row["active"] and row["value"] == 6e-3 and row["t"] == 10.0
    assert rows[1]["source"] == "predicted"
    s.on_alarm(alarm(3, 7, 14.0))
    row = s.snapshot()["alarms"][0]
    assert not row["active"] and row["t_clear"] == 14.0 and row["acknowledged"] is None
    s.take_update()
    assert s.acknowledge(row["key"], "127.0.0.1") and not s.acknowledge("no such key")
    upd = s.take_update()
    assert [a["key"] for a in upd["alarms"]] == [row["key"]]
    assert upd["alarms"][0]["acknowledged"] == {"t": 50.0, "by": "127.0.0.1"}
    s.on_alarm(alarm(2, 7, 20.0))              # a restarted comparator counts from 1 again: a new row
    assert len(s.snapshot()["alarms"]) == 3


def test_passage_replaced_by_its_prediction_and_nan_is_null():
    s = ViewState(max_passages=2)
    def passage(pid, start, predicted):
        return {"passage_id": pid, "origin": 0, "vehicle": "t2006", "vehicle_score": 0.9, "speed": 8.0,
                "speed_uncertainty": None, "speed_method": "axle_spacing", "speed_note": "", "start": _t(start),
                "end": _t(start + 5), "sensors": [{"sensor_id": "geo1", "axis": "z", "measured_ppv": 1e-3,
                                                  "predicted_ppv": predicted, "ppv_error_db": None}]}
    s.on_passage(passage("a", 1.0, None))
    s.on_passage(passage("a", 1.0, 2e-3))
    s.on_passage(passage("b", 10.0, float("nan")))
    s.on_passage(passage("c", 20.0, None))     # only the last two are kept
    snap = s.snapshot()
    assert [p["passage_id"] for p in snap["passages"]] == ["b", "c"]
    assert snap["passages"][0]["sensors"][0]["predicted_ppv"] is None
    json.dumps(snap, allow_nan=False)
    s2 = ViewState()
    s2.on_passage(passage("a", 1.0, None))
    s2.on_passage(passage("a", 1.0, 2e-3))
    assert [p["sensors"][0]["predicted_ppv"] for p in s2.snapshot()["passages"]] == [2e-3]


def test_recorder_status_and_node_health_from_diagnostics():
    clock = [100.0]
    s = ViewState(clock=lambda: clock[0], disk_free=lambda path: 123456789 if path == "/bags/x" else None)
    s.on_diagnostics(diag("recorder",
                          ("railvib recorder", 0, "recording", "/bags/x",
                           {"bytes": "2048", "files": "1", "messages": "77", "dropped_by_recorder": "0"}),
                          ("railvib recorder: /railvib/sensors/geo1", 1, "completeness 99.500 %",
                           "/railvib/sensors/geo1", {"completeness": "0.995", "lost_in_transport": "2"})))
    clock[0] = 103.0
    s.on_diagnostics(diag("comparator", ("railvib comparator", 2, "sensor silent", "", {})))
    clock[0] = 106.0
    snap = s.snapshot()
    r = snap["recorder"]
    assert (r["bag"], r["bytes"], r["files"], r["messages"], r["dropped"], r["free_bytes"]) == \
        ("/bags/x", 2048.0, 1.0, 77.0, 0.0, 123456789)
    assert r["topics"] == [{"topic": "/railvib/sensors/geo1", "completeness": 0.995, "level": 1,
                            "message": "completeness 99.500 %",
                            "values": {"completeness": "0.995", "lost_in_transport": "2"}}]
    assert r["stale"]   # 6 s without news
    health = {d["name"]: d for d in snap["diagnostics"]}
    assert health["railvib comparator"]["level"] == 2 and not health["railvib comparator"]["stale"]
    assert health["railvib comparator"]["node"] == "comparator" and health["railvib recorder"]["age_s"] == 6.0


def test_free_disk_only_for_a_folder_on_this_machine(tmp_path):
    from railvib.view.state import disk_free_bytes
    assert disk_free_bytes(str(tmp_path)) == pytest.approx(shutil.disk_usage(tmp_path).free, rel=0.05)
    assert disk_free_bytes(str(tmp_path / "elsewhere" / "bag")) is None and disk_free_bytes("") is None


# ------------------------------------------------------------------------------------------------
# token, host and origin checks


def test_token_check():
    assert token_ok("", "/", {})
    assert token_ok("s3cret-token", "/?token=s3cret-token", {})
    assert token_ok("s3cret-token", "/ws", {"x-railvib-token": "s3cret-token"})
    assert token_ok("s3cret-token", "/", {"authorization": "Bearer s3cret-token"})
    assert not token_ok("s3cret-token", "/", {})
    assert not token_ok("s3cret-token", "/?token=s3cret-tokeN", {"x-railvib-token": "wrong"})
    assert not token_ok("s3cret-token", "/?token=", {"authorization": "Basic s3cret-token"})


def test_listen_rules():
    check_listen("127.0.0.1", "")
    check_listen("::1", "")
    check_listen("localhost", "")
    check_listen("0.0.0.0", "abcdefgh")
    with pytest.raises(ValueError, match=r"--host 0.0.0.0 is reachable from other machines: give --token"):
        check_listen("0.0.0.0", "")
    with pytest.raises(ValueError, match=r"--host 192.168.1.5 .*give --token"):
        check_listen("192.168.1.5", "")
    with pytest.raises(ValueError, match=r"--token: expected at least 8 characters .* got 3 characters$"):
        check_listen("0.0.0.0", "abc")
    with pytest.raises(ValueError, match=r"including ' /'"):
        check_listen("127.0.0.1", "abc def/ghij")


def test_host_and_origin_checks():
    assert host_ok({"host": "127.0.0.1:8080"}, 8080) and host_ok({"host": "localhost:8080"}, 8080)
    assert host_ok({"host": "[::1]:8080"}, 8080) and host_ok({"host": "127.0.0.1"}, 8080)
    assert not host_ok({"host": "evil.example:8080"}, 8080) and not host_ok({"host": "127.0.0.1:9"}, 8080)
    assert not host_ok({}, 8080)
    assert origin_ok({"host": "127.0.0.1:8080"}) and origin_ok({"host": "127.0.0.1:8080", "origin": "http://127.0.0.1:8080"})
    assert not origin_ok({"host": "127.0.0.1:8080", "origin": "http://evil.example"})
    assert parse_request(b"GET /x?token=a HTTP/1.1\r\nHost: h\r\nX-A:  b \r\n\r\n") == ("GET", "/x?token=a", {"host": "h", "x-a": "b"})
    with pytest.raises(ValueError, match="bad request line"):
        parse_request(b"GARBAGE\r\n\r\n")


# ------------------------------------------------------------------------------------------------
# the server over a real socket (no ROS)


def _http(port, target, headers=None, host="127.0.0.1"):
    h = {"Host": f"127.0.0.1:{port}"} | (headers or {})
    with socket.create_connection((host, port), timeout=5) as c:
        c.sendall((f"GET {target} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in h.items()) + "\r\n").encode())
        data = b""
        while chunk := c.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    return int(head.split()[1]), head.decode("latin-1"), body


class WsClient(ws.Client):
    """The core's tiny client, with JSON on top."""

    def __init__(self, port, target="/ws", headers=None):
        super().__init__("127.0.0.1", port, target, headers)
        self.c = self.sock

    def send(self, obj):
        self.send_text(json.dumps(obj))

    def recv_json(self, type_=None):
        while True:
            f = self.recv()
            assert f.opcode == ws.OP_TEXT and f.fin
            msg = json.loads(f.payload)
            if type_ is None or msg["type"] == type_:
                return msg


@pytest.fixture
def server():
    state = ViewState()
    srv = ViewServer(state, "127.0.0.1", 0, push_period_s=0.05)
    srv.start()
    yield srv
    srv.stop()


def test_server_pages_snapshot_updates_and_acknowledgement(server):
    port = server.port
    code, head, body = _http(port, "/")
    assert code == 200 and "text/html" in head and b'src="app.js"' in body
    assert "Content-Security-Policy: default-src 'self'" in head
    for path in ("/app.js", "/style.css"):
        code, _, body = _http(port, path)
        assert code == 200 and b"http://" not in body and b"https://" not in body   # nothing from outside
    assert _http(port, "/nothing")[0] == 404
    assert _http(port, "/", {"Host": "evil.example"})[0] == 403      # DNS rebinding
    server.state.on_metrics(metrics("geo1", 100.0, ppv=1.5e-3, kb_fmax=0.05))
    server.state.on_alarm(alarm(2, 3, 99.0))
    cl = WsClient(port)
    try:
        assert cl.status == 101 and f"Sec-WebSocket-Accept: {cl.expected_accept}" in cl.head
        snap = cl.recv_json()
        assert snap["type"] == "snapshot" and snap["metrics"][0]["axes"]["z"]["ppv"] == 1.5e-3
        key = snap["alarms"][0]["key"]
        server.state.on_metrics(metrics("geo1", 101.0, ppv=2.5e-3, kb_fmax=0.07))
        upd = cl.recv_json("update")
        while not upd["metrics"]:
            upd = cl.recv_json("update")
        assert upd["metrics"][-1]["axes"]["z"]["ppv"] == 2.5e-3 and upd["metrics"][-1]["t"] == 101.0
        cl.send({"ack": key})
        assert cl.recv_json("ack") == {"type": "ack", "key": key, "ok": True}
        upd = cl.recv_json("update")
        while not upd["alarms"]:
            upd = cl.recv_json("update")
        assert upd["alarms"][0]["acknowledged"]["by"] == "127.0.0.1"
        cl.send({"ack": "nope"})
        assert cl.recv_json("ack")["ok"] is False
        cl.send([1, 2])
        assert cl.recv_json("error")["message"].startswith('expected {"ack": KEY}')
        cl.c.sendall(ws.encode_frame(b"unmasked"))   # a protocol error closes with 1002
        f = cl.recv()
        while f.opcode != ws.OP_CLOSE:
            f = cl.recv()
        assert ws.close_code(f.payload) == 1002
    finally:
        cl.close()
    assert server.state.snapshot()["alarms"][0]["acknowledged"] is not None   # kept, not deleted


def test_server_refuses_bad_handshakes(server):
    assert WsClient(server.port, headers={"Sec-WebSocket-Version": "8"}).status == 426
    assert WsClient(server.port, headers={"Sec-WebSocket-Key": "short"}).status == 400
    assert WsClient(server.port, headers={"Origin": "http://evil.example"}).status == 403


def test_token_required_on_every_request():
    srv = ViewServer(ViewState(), "127.0.0.1", 0, token="tok-12345678", push_period_s=0.05)
    srv.start()
    try:
        p = srv.port
        assert _http(p, "/")[0] == 403 and _http(p, "/app.js")[0] == 403 and _http(p, "/state.json")[0] == 403
        assert _http(p, "/?token=wrong-1234")[0] == 403
        assert WsClient(p).status == 403 and WsClient(p, "/ws?token=bad-bad-bad").status == 403
        code, _, body = _http(p, "/?token=tok-12345678")
        assert code == 200 and b'src="app.js?token=tok-12345678"' in body   # the page's own requests carry it
        assert _http(p, "/app.js", {"X-Railvib-Token": "tok-12345678"})[0] == 200
        assert _http(p, "/state.json", {"Authorization": "Bearer tok-12345678"})[0] == 200
        cl = WsClient(p, "/ws?token=tok-12345678")
        assert cl.status == 101 and cl.recv_json()["type"] == "snapshot"
        cl.close()
    finally:
        srv.stop()


def test_port_in_use_is_one_line_error(server):
    with pytest.raises(ValueError, match=rf"^cannot listen on 127.0.0.1:{server.port}: Address already in use \(choose another --port\)$"):
        ViewServer(ViewState(), "127.0.0.1", server.port)


# ------------------------------------------------------------------------------------------------
# the page in headless Chromium against live nodes (the simulated world)

import re
import shutil
import subprocess
import sys

from tests.conftest import ROOT, stop

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-proxy-server",
         "--remote-debugging-port=0", "--window-size=1280,2400"]

#: a child that publishes N previews of sensor "tview" at 20 Hz (closed-form values) and one alarm
PUBLISHER = r"""
import math, sys, time
import numpy as np
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from railvib_msgs.msg import VibrationAlarm, VibrationPreview
from nodes import qos
from nodes.ros_util import to_stamp
N = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node("test_view_publisher")
pub = node.create_publisher(VibrationPreview, "/railvib/preview/tview", QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
alarms = node.create_publisher(VibrationAlarm, "/railvib/alarms", qos.ALARMS)
t_end = time.monotonic() + 40
while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
    rclpy.spin_once(node, timeout_sec=0.1)
a = VibrationAlarm(severity=2, source=0, episode_id=424242, standard="DIN 4150-3", clause="line 2, foundation, short-term",
                   sensor_id="tview", axis="z", quantity="ppv", value=6.5e-3, limit=5e-3, frequency=12.0,
                   text="test alarm: PPV 6.5 mm/s above 5 mm/s")
a.header.stamp = to_stamp(time.time())
alarms.publish(a)
for k in range(N):
    m = VibrationPreview(sensor_id="tview", axes=["z"], interval_s=0.05)
    m.header.stamp = to_stamp(1.0e9 + 0.05 * k)
    m.header.frame_id = "test_location"
    v = 1e-3 * math.sin(k / 5.0)
    m.peak_m_s = [abs(v) + 1e-4]
    m.v_m_s = [v]
    m.kb_f = [0.01 * (k % 50)]
    pub.publish(m)
    rclpy.spin_once(node, timeout_sec=0.05)
print("published", flush=True)
t_end = time.monotonic() + 60
while time.monotonic() < t_end:
    rclpy.spin_once(node, timeout_sec=0.2)
"""


class Cdp:
    """Chromium's DevTools protocol over its WebSocket (our own client framing): one page target."""

    def __init__(self, ws_url):
        m = re.match(r"ws://([^:/]+):(\d+)(/.*)", ws_url)
        self.c = WsClient(int(m.group(2)), m.group(3))
        assert self.c.status == 101, self.c.head
        self.next_id, self.events, self.session = 0, [], None

    def call(self, method, session=True, timeout=30, **params):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params}
        if session and self.session:
            msg["sessionId"] = self.session
        self.c.c.sendall(ws.mask_frame(json.dumps(msg).encode(), mask=os.urandom(4)))
        self.c.c.settimeout(timeout)
        while True:
            f = self.c.recv()
            if f.opcode != ws.OP_TEXT:
                continue
            got = json.loads(f.payload)
            if got.get("id") == self.next_id:
                assert "error" not in got, got
                return got["result"]
            self.events.append(got)

    def open(self, url):
        target = self.call("Target.createTarget", session=False, url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", session=False, targetId=target, flatten=True)["sessionId"]
        self.call("Network.enable")
        self.call("Page.enable")
        self.call("Runtime.enable")
        self.call("Page.navigate", url=url)

    def js(self, expression):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        assert "exceptionDetails" not in r, r
        return r["result"].get("value")

    def wait_js(self, expression, timeout_s=40.0):
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            value = self.js(expression)
            if value:
                return value
            time.sleep(0.25)
        raise AssertionError(f"page never satisfied {expression}")

    def exceptions(self):
        return [e["params"]["exceptionDetails"] for e in self.events if e.get("method") == "Runtime.exceptionThrown"]

    def requests(self):
        return [e["params"]["request"]["url"] for e in self.events if e.get("method") == "Network.requestWillBeSent"] + \
               [e["params"]["url"] for e in self.events if e.get("method") == "Network.webSocketCreated"]


def _wait_line(path, pattern, timeout_s, proc=None):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        text = path.read_text(errors="replace") if path.exists() else ""
        m = re.search(pattern, text)
        if m:
            return m
        if proc is not None and proc.poll() is not None:
            break
        time.sleep(0.1)
    raise AssertionError(f"no {pattern!r} in {path}:\n{path.read_text(errors='replace')[-3000:] if path.exists() else ''}")


def _spawn(args, env, log):
    fh = open(log, "w")
    return subprocess.Popen([sys.executable, *args], env=env, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT, text=True)


N_PREVIEW = 60
PAGE_ROWS_JS = """JSON.stringify([...document.querySelectorAll('td[id^="kbfmax-"][data-t]')].map(td => {
  const k = td.id.slice(7), i = k.lastIndexOf('-');
  return {sensor: k.slice(0, i), axis: k.slice(i + 1), t: Number(td.dataset.t), kb_fmax: td.dataset.value ?? null,
          ppv: document.getElementById('ppv-' + k).dataset.value ?? null}; }))"""


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium here (Debian: apt-get install -y chromium); the browser "
                                             "test of the live view needs it")
def test_page_in_headless_chromium_shows_the_topics(ros_env, tmp_path):
    bags = tmp_path / "bags"
    procs = {}
    try:
        procs["daq"] = _spawn(["-m", "nodes.sensor_driver", "--ros-args", "-r", "__node:=daq", "-p",
                               f"sensors_file:={ROOT / 'config/sensors/world_tram_line.yaml'}"], ros_env, tmp_path / "daq.log")
        procs["comparator"] = _spawn(["-m", "nodes.comparator", "--ros-args", "-r", "__node:=comparator", "-p",
                                      "estimate_speed:=false"], ros_env, tmp_path / "comparator.log")
        procs["recorder"] = _spawn(["-m", "nodes.recorder", "--ros-args", "-r", "__node:=recorder", "-p",
                                    f"bags_dir:={bags}", "-p", "campaign:=viewtest"], ros_env, tmp_path / "recorder.log")
        procs["view"] = _spawn(["-m", "nodes.view", "--port", "0", "--ros-args", "-r", "__node:=view"], ros_env,
                               tmp_path / "view.log")
        procs["echo"] = _spawn(["-m", "nodes.echo", "/railvib/metrics", "--timeout", "120"], ros_env, tmp_path / "echo.log")
        procs["echo_passages"] = _spawn(["-m", "nodes.echo", "/railvib/passages", "--timeout", "120"], ros_env,
                                        tmp_path / "echo_passages.log")
        procs["pub"] = _spawn(["-c", PUBLISHER, str(N_PREVIEW)], ros_env, tmp_path / "pub.log")
        port = int(_wait_line(tmp_path / "view.log", r"railvib view: http://127\.0\.0\.1:(\d+)/", 30, procs["view"]).group(1))
        profile = tmp_path / "chromium-profile"
        with open(tmp_path / "chromium.log", "w") as fh:
            procs["chromium"] = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
                                                 stdout=fh, stderr=subprocess.STDOUT)
        ws_url = _wait_line(tmp_path / "chromium.log", r"DevTools listening on (ws://\S+)", 30, procs["chromium"]).group(1)
        cdp = Cdp(ws_url)
        url = f"http://127.0.0.1:{port}/"
        cdp.open(url)
        # metrics of the world's sensors, the test's preview and alarm, the recorder
        cdp.wait_js("document.querySelectorAll('td[id^=\"kbfmax-\"][data-t]').length >= 8")
        _wait_line(tmp_path / "pub.log", "published", 40, procs["pub"])
        cdp.wait_js("document.querySelector('#alarms button[data-key^=\"0:tview:z:ppv:424242\"]') !== null")
        cdp.wait_js("document.getElementById('rec-bytes') && Number(document.getElementById('rec-bytes').dataset.value) > 0")
        time.sleep(1.0)
        # (1) the numbers on the page are those on /railvib/metrics, as another subscriber got them
        rows = json.loads(cdp.js(PAGE_ROWS_JS))
        time.sleep(1.5)   # the echo has written the same stamps by now
        echoed = {}
        for line in (tmp_path / "echo.log").read_text().splitlines():
            if line.startswith("{"):
                m = json.loads(line)["msg"]
                for ax in m["axes"]:
                    echoed[(m["sensor_id"], ax["axis"], round(m["header"]["stamp"]["sec"] + m["header"]["stamp"]["nanosec"] * 1e-9, 6))] = ax
        assert {r["sensor"] for r in rows} >= {"track_edge", "foundation", "top_floor", "far_field"}
        for r in rows:
            ax = echoed[(r["sensor"], r["axis"], round(r["t"], 6))]
            assert (None if r["kb_fmax"] is None else float(r["kb_fmax"])) == ax["kb_fmax"]
            assert (None if r["ppv"] is None else float(r["ppv"])) == ax["ppv"]
            assert ax["ppv"] is not None and ax["ppv"] > 0
        # (2) the preview: KB_F now is the last published value, float32 of 0.01 * ((N-1) % 50)
        kb_now = float(cdp.js("document.getElementById('kbf-tview-z').dataset.value"))
        assert kb_now == float(np.float32(0.01 * ((N_PREVIEW - 1) % 50)))
        assert cdp.js("document.getElementById('title-tview').textContent").startswith("tview · test_location")
        # (3) updates at >= 2 Hz: WebSocket messages counted by the page over 3 s
        c0, t0 = int(cdp.js("document.getElementById('updates').dataset.count")), time.monotonic()
        time.sleep(3.0)
        c1, t1 = int(cdp.js("document.getElementById('updates').dataset.count")), time.monotonic()
        rate = (c1 - c0) / (t1 - t0)
        lag = cdp.js("document.getElementById('lag').dataset.value")
        print(f"view: {rate:.2f} updates/s in the page, lag of the last batch {lag} s")
        assert rate >= 2.0
        # (4) acknowledge the alarm: shown acknowledged, kept in the list and in the state
        cdp.js("document.querySelector('#alarms button[data-key^=\"0:tview:z:ppv:424242\"]').click()")
        cdp.wait_js("document.querySelector('#alarms tr[data-key^=\"0:tview:z:ppv:424242\"] td[data-acknowledged=\"true\"]') !== null")
        code, _, body = _http(port, "/state.json")
        row = next(a for a in json.loads(body)["alarms"] if a["episode_id"] == 424242)
        assert code == 200 and row["acknowledged"]["by"] == "127.0.0.1" and row["value"] == 6.5e-3
        # (5) the recorder's status and free disk, the nodes' health
        bag = cdp.js("document.getElementById('rec-bag').textContent")
        assert bag.startswith(str(bags / "viewtest"))
        free = float(cdp.js("document.getElementById('rec-free').dataset.value"))
        assert free == pytest.approx(shutil.disk_usage(bag).free, rel=0.05)
        nodes_seen = set(cdp.js("JSON.stringify([...document.querySelectorAll('#health tr[data-status]')].map(tr => tr.children[0].textContent))")
                         and json.loads(cdp.js("JSON.stringify([...document.querySelectorAll('#health tr[data-status]')].map(tr => tr.children[0].textContent))")))
        assert {"daq", "comparator", "recorder", "view"} <= nodes_seen
        # (6) nothing was requested from anywhere but the view
        reqs = cdp.requests()
        assert reqs and all(u.startswith((url, f"ws://127.0.0.1:{port}/")) for u in reqs), reqs
        # (6b) the world's first tram (8 s in) as a passage: measured values as published
        cdp.wait_js("document.querySelector('#passages tr[data-passage] td[data-field=\"measured_ppv\"][data-value]') !== null")
        time.sleep(0.5)
        shown = json.loads(cdp.js("""JSON.stringify([...document.querySelectorAll('#passages tr[data-passage]')].map(tr =>
            [tr.dataset.passage, tr.dataset.channel, (tr.querySelector('td[data-field="measured_ppv"]') || {dataset: {}}).dataset.value ?? null,
             (tr.querySelector('td[data-field="measured_kb_fmax"]') || {dataset: {}}).dataset.value ?? null]))"""))
        published = {}
        for line in (tmp_path / "echo_passages.log").read_text().splitlines():
            if line.startswith("{"):
                p = json.loads(line)["msg"]
                for r in p["sensors"]:
                    published[(p["passage_id"], f"{r['sensor_id']}/{r['axis']}")] = (r["measured_ppv"], r["measured_kb_fmax"])
        assert shown
        for pid, channel, ppv, kb in shown:
            if channel is None:
                continue
            assert (None if ppv is None else float(ppv), None if kb is None else float(kb)) == published[(pid, channel)]
        assert not cdp.exceptions(), cdp.exceptions()   # the page's script never threw
        # (7) a screenshot, not blank (kept in the test's tmp dir)
        png = base64.b64decode(cdp.call("Page.captureScreenshot", format="png")["data"])
        (tmp_path / "view.png").write_bytes(png)
        import matplotlib.image
        img = matplotlib.image.imread(tmp_path / "view.png")
        assert img.shape[0] > 100 and len(np.unique((img[..., :3] * 255).astype(int).reshape(-1, 3), axis=0)) > 20
    finally:
        for name in ("chromium", "pub", "echo", "echo_passages", "view", "recorder", "comparator", "daq"):
            if name in procs:
                stop(procs[name])
    assert procs["view"].returncode == 0, (tmp_path / "view.log").read_text()[-3000:]


# ------------------------------------------------------------------------------------------------
# the command line and the campaign entry


@pytest.mark.parametrize("args,message", [
    (["--host", "0.0.0.0"], "railvib view: --host 0.0.0.0 is reachable from other machines: give --token T "
                            "(at least 8 characters of A-Z a-z 0-9 - . _ ~), or listen on 127.0.0.1"),
    (["--host", "0.0.0.0", "--token", "short"], "railvib view: --token: expected at least 8 characters of "
                                                "A-Z a-z 0-9 - . _ ~, got 5 characters"),
    (["--port", "70000"], "railvib view: argument --port: expected an integer in [0, 65535], got 70000 "
                          "(see railvib view --help)"),
    (["--history-s", "-1"], "railvib view: argument --history-s: expected a number > 0, got -1 (see railvib view --help)"),
    (["--host", "192.0.2.1"], "railvib view: cannot listen on 192.0.2.1:8080: Cannot assign requested address"),
])
def test_bad_command_lines_exit_2_with_one_line(ros_env, args, message):
    if args[:2] == ["--host", "192.0.2.1"]:   # an address of no interface here (TEST-NET-1)
        args = args + ["--token", "abcdefgh12"]
    r = subprocess.run([sys.executable, "-m", "railvib.cli", "view", *args], env=ros_env, cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith(message), r.stderr
    assert "Traceback" not in r.stderr


def test_help_names_every_option_with_its_default(ros_env):
    r = subprocess.run([sys.executable, "-m", "railvib.cli", "view", "--help"], env=ros_env, cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    for opt, text in (("--port", "default 8080"), ("--host", "default 127.0.0.1"), ("--token", "0.0.0.0"),
                      ("--history-s", "default 600"), ("--waveform-s", "default 30")):
        assert opt in r.stdout and text in " ".join(r.stdout.split()), (opt, r.stdout)


def test_a_campaign_may_run_the_view(tmp_path):
    from railvib.campaign import load_campaign
    from railvib.config import ConfigError
    path = tmp_path / "c.yaml"
    path.write_text("campaign: v\nnodes:\n  - name: view\n    node: view\n    params: {port: 8090, host: 127.0.0.1}\n")
    spec = load_campaign(path).nodes[0]
    assert (spec.module, spec.params["port"]) == ("nodes.view", 8090)
    path.write_text("campaign: v\nnodes:\n  - name: view\n    node: view\n    params: {port: eighty}\n")
    with pytest.raises(ConfigError, match="port"):
        load_campaign(path)
