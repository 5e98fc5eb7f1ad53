"""railvib view: the WebSocket framing (RFC 6455), the state model (messages in, JSON out), the token
and host checks, the server over a real socket, and the page in headless Chromium against live nodes."""
import base64
import hashlib
import json
import math
import os
import socket
import struct
import time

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
    snap = json.loads(json.dumps(s.snapshot(), allow_nan=False))
    assert snap["type"] == "snapshot" and snap["sensors"]["geo1"]["axes"] == ["z"]
    assert snap["sensors"]["geo1"]["location"] == "loc1"
    m = snap["metrics"]
    # 10 s of history kept: stamps 104..114 (the newest is 114)
    assert [e["t"] for e in m] == [100.0 + k for k in range(4, 15)]
    assert m[-1]["axes"]["z"]["ppv"] == pytest.approx(14e-3) and m[-1]["axes"]["z"]["kb_ftm"] is None
    assert m[-1]["axes"]["z"]["ppv_limit"] == 5e-3 and m[-1]["axes"]["z"]["a_u"] == 0.15
    p = snap["preview"]
    assert len(p) == 41 and p[-1]["v"] == [pytest.approx(99e-4)] and p[-1]["kb_f"] == [pytest.approx(0.099)]
    upd = s.take_update()   # everything since the start is new
    assert len(upd["metrics"]) == 15 and len(upd["preview"]) == 100 and upd["lag_s"] == 0.0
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


class WsClient:
    """A tiny WebSocket client for the tests: handshake, masked text out, server frames in."""

    def __init__(self, port, target="/ws", headers=None):
        self.c = socket.create_connection(("127.0.0.1", port), timeout=5)
        key = base64.b64encode(os.urandom(16)).decode()
        h = {"Host": f"127.0.0.1:{port}", "Upgrade": "websocket", "Connection": "Upgrade",
             "Sec-WebSocket-Key": key, "Sec-WebSocket-Version": "13"} | (headers or {})
        self.c.sendall((f"GET {target} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in h.items()) + "\r\n").encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            chunk = self.c.recv(4096)
            if not chunk:
                break
            self.buf += chunk
        head, _, self.buf = self.buf.partition(b"\r\n\r\n")
        self.head = head.decode("latin-1")
        self.status = int(self.head.split()[1])
        self.expected_accept = ws.accept_key(key)

    def send(self, obj):
        self.c.sendall(ws.mask_frame(json.dumps(obj).encode(), mask=os.urandom(4)))

    def recv(self):
        while True:
            got = ws.parse_frame(self.buf, require_mask=False, max_payload=1 << 30)
            if got:
                frame, used = got
                self.buf = self.buf[used:]
                return frame
            chunk = self.c.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk

    def recv_json(self, type_=None):
        while True:
            f = self.recv()
            assert f.opcode == ws.OP_TEXT and f.fin
            msg = json.loads(f.payload)
            if type_ is None or msg["type"] == type_:
                return msg

    def close(self):
        self.c.close()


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
