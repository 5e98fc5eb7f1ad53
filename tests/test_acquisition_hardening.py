"""Acquisition that survives what a network, a cable or a file sends (issue 11, items 1, 2, 9):
bounded parsers, implausible times dropped without moving the stream, the kernel's drop count,
exclusive ports, devices checked at load and at start (exit code 2), the file backend on the
validated reader, and a file replay that resumes where it stopped."""
import json
import os
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from railvib.acquisition.backends.base import DeviceError
from railvib.acquisition.backends.file import FileBackend
from railvib.acquisition.backends.serial_line import data_line, frame, header_line, parse_line
from railvib.acquisition.backends.udp_shake import parse_datagram
from railvib.acquisition.config import load_device_config
from railvib.acquisition.driver import Acquisition
from railvib.config import ConfigError
from tests.conftest import ROOT

COUNTS_PER_M_S = 3.6e8


def _udp_yaml(tmp_path, port, name="udp.yaml", extra=""):
    p = tmp_path / name
    p.write_text(f"""device: shake
chunk_s: 0.25
backend: {{type: udp, host: 127.0.0.1, port: {port}, sample_rate_hz: 100{extra}}}
sensors:
  - id: shake1
    kind: geophone
    axes: [{{axis: z, channel: EHZ, calibration: {{input: geophone, volts_per_count: 1.0, sensitivity: {COUNTS_PER_M_S}}}}}]
""")
    return p


def _free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _datagram(t0, counts):
    t = "%.3f" % t0 if abs(t0) < 1e12 else repr(t0)
    return ("{'EHZ', %s, %s}" % (t, ", ".join(str(int(c)) for c in counts))).encode()


def _drain(acq, want_chunks, timeout_s=5.0):
    out = []
    t_end = time.monotonic() + timeout_s
    while len(out) < want_chunks and time.monotonic() < t_end:
        out += acq.step(0.02)
    return out


# ---------------------------------------------------------------------------- UDP parser bounds
def test_a_400_digit_count_is_a_malformed_datagram_not_a_crash():
    with pytest.raises(ValueError, match="characters"):
        parse_datagram(b"{'EHZ', 1.0, " + b"9" * 400 + b"}")
    with pytest.raises(ValueError, match="2\\^31"):
        parse_datagram(b"{'EHZ', 1.0, 99999999999}")   # 11 digits: fits the length, not an int32 ADC


def test_datagram_sample_count_and_size_are_bounded():
    ok = _datagram(1.0, range(100))
    assert parse_datagram(ok, max_samples=100)[2].size == 100
    with pytest.raises(ValueError, match="101 samples; at most 100"):
        parse_datagram(_datagram(1.0, range(101)), max_samples=100)
    big = _datagram(1.0, [-12345] * 8000)   # ~60 kB, valid-looking
    assert len(big) > 55_000
    with pytest.raises(ValueError, match="bytes; at most"):
        parse_datagram(big, max_samples=100)


# ---------------------------------------------------------------------------- UDP end to end on loopback
def test_hostile_datagrams_do_not_stop_the_real_data(tmp_path):
    """A 400-digit count, t0 = 1e300, a 64 kB datagram of ~218 s of future samples, a repeat, a
    datagram 1 s ahead and one 30 s ahead of the stream: each counted, and the real data around them arrive complete with their own stamps."""
    port = _free_port()
    acq = Acquisition(load_device_config(_udp_yaml(tmp_path, port)))
    acq.start()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = round(time.time() - 100.0, 2)    # a real Shake's clock, 100 s behind the host
    sent = {k: (1000 * np.sin(0.3 * np.arange(25 * k, 25 * (k + 1)))).astype(int) for k in range(14)}

    def real(k):
        tx.sendto(_datagram(t0 + 0.25 * k, sent[k]), ("127.0.0.1", port))

    chunks = []
    for k in range(4):
        real(k)
    chunks += _drain(acq, 4)
    hostile = [b"{'EHZ', %.3f, 5, %s, 7}" % (t0 + 1.0, b"9" * 400),      # huge count
               _datagram(1e300, sent[4]),                                 # time far in the future
               _datagram(t0 + 1.0, [7] * 21800),                           # 218 s of samples in 64 kB
               _datagram(t0 + 0.5, sent[2]),                              # a repeat of datagram 2
               _datagram(t0 + 31.0, sent[4])]                             # a lone jump of 30 s
    for d in hostile[:3]:
        tx.sendto(d, ("127.0.0.1", port))
    tx.sendto(hostile[3], ("127.0.0.1", port))
    for k in range(4, 8):
        real(k)
    tx.sendto(_datagram(t0 + 3.0, sent[4]), ("127.0.0.1", port))   # 1 s ahead of the stream (at t0 + 2 s)
    real(8)
    tx.sendto(hostile[4], ("127.0.0.1", port))
    for k in range(9, 14):
        real(k)
    chunks += _drain(acq, 14 - len(chunks))
    acq.stop()
    tx.close()
    assert [c.sequence for c in chunks] == list(range(14))
    for k, c in enumerate(chunks):
        assert c.t0_s == pytest.approx(t0 + 0.25 * k, abs=1e-6)
        assert c.flags == 0 and c.samples.shape == (1, 25)
        assert np.allclose(c.samples[0], sent[k] / COUNTS_PER_M_S, rtol=1e-12)
    cnt = acq.backend.counters
    assert cnt.malformed == 2            # the huge count and the 60 kB datagram
    # the 1 s jump is dropped once the stream passes it; the 30 s one still waits for a continuation
    assert cnt.dropped == {"time_future": 1, "time_overlap": 1, "time_jump": 1}
    assert acq.backend.guard.held() == 1
    assert cnt.packets == 14 + 6


def test_a_stray_first_datagram_does_not_set_the_stream_origin(tmp_path):
    port = _free_port()
    acq = Acquisition(load_device_config(_udp_yaml(tmp_path, port)))
    acq.start()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = round(time.time() - 50.0, 2)
    tx.sendto(_datagram(3.0, np.ones(25)), ("127.0.0.1", port))   # 1970: a device without its clock yet
    for k in range(3):
        tx.sendto(_datagram(t0 + 0.25 * k, np.full(25, k)), ("127.0.0.1", port))
    chunks = _drain(acq, 3)
    acq.stop()
    tx.close()
    assert [c.t0_s for c in chunks] == pytest.approx([t0, t0 + 0.25, t0 + 0.5], abs=1e-6)
    assert not any(c.flags for c in chunks)
    assert acq.backend.counters.dropped == {"time_jump": 1}


def _read_all(acq):
    """Poll until nothing more is waiting on the socket."""
    while True:
        before = acq.backend.counters.packets
        acq.step(0.0)
        if acq.backend.counters.packets == before:
            return


def test_kernel_drops_are_counted_from_so_rxq_ovfl(tmp_path):
    """Datagrams sent while the driver does not read overflow the receive buffer: every one that
    was sent is either received or counted by the kernel."""
    port = _free_port()
    acq = Acquisition(load_device_config(_udp_yaml(tmp_path, port)))
    acq.start()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    payload = _datagram(time.time() - 10.0, np.zeros(40))
    n = 0
    while acq.backend.counters.os_dropped == 0 and n < 400_000:
        for _ in range(20_000):
            tx.sendto(payload, ("127.0.0.1", port))
        n += 20_000
        _read_all(acq)        # the drop count rides on a received datagram
    tx.sendto(payload, ("127.0.0.1", port))   # one more, after the buffer drained: carries the total
    n += 1
    acq.step(0.2)
    _read_all(acq)
    acq.stop()
    tx.close()
    c = acq.backend.counters
    assert c.os_dropped > 0
    assert c.packets + c.os_dropped == n


def test_a_second_driver_on_the_same_port_fails_at_start_naming_it(tmp_path):
    port = _free_port()
    a = Acquisition(load_device_config(_udp_yaml(tmp_path, port)))
    a.start()
    b = Acquisition(load_device_config(_udp_yaml(tmp_path, port, "b.yaml")))
    try:
        with pytest.raises(ConfigError) as err:
            b.start()
    finally:
        a.stop()
    msg = str(err.value)
    assert "\n" not in msg and "b.yaml: field 'backend.port'" in msg
    assert f"UDP port {port} on 127.0.0.1 is already in use (another sensor_driver?)" in msg


@pytest.mark.parametrize("backend, field, expected", [
    ("{type: udp, port: 99999}", "backend.port", "a UDP port 1..65535, got 99999"),
    ("{type: udp, port: 0}", "backend.port", "an integer >= 1, got 0"),
    ("{type: udp, port: 8888, host: no.such.host.invalid}", "backend.host", "resolvable host name"),
    ("{type: udp, port: 8888, max_samples: 0}", "backend.max_samples", "an integer >= 1"),
    ("{type: udp, port: 8888, max_future_s: -1}", "backend.max_future_s", "a positive number"),
    ("{type: serial, port: /dev/no_such_tty}", "backend.port", "an existing serial device"),
    ("{type: serial, port: /dev/null, baud: 1234}", "backend.baud", "one of 9600, 115200"),
])
def test_ports_hosts_and_devices_are_checked_at_load(tmp_path, backend, field, expected):
    p = tmp_path / "s.yaml"
    p.write_text(f"device: d\nbackend: {backend}\nsensors:\n  - id: g\n    kind: geophone\n"
                 "    axes: [{axis: z, channel: EHZ, calibration: {input: geophone}}]\n")
    with pytest.raises(ConfigError) as err:
        load_device_config(p)
    assert f"{p}: field '{field}'" in str(err.value) and expected in str(err.value)


def test_an_unknown_location_names_file_field_value_and_the_allowed_ones(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("device: d\nbackend: {type: udp, port: 8888}\nsensors:\n  - id: g\n    kind: geophone\n"
                 "    location: roof\n    axes: [{axis: z, channel: EHZ, calibration: {input: geophone}}]\n")
    with pytest.raises(ConfigError) as err:
        load_device_config(p)
    assert str(err.value) == (f"{p}: field 'sensors[0].location': expected a DIN 4150-3 location: one of "
                              "foundation, top_floor, floor_slab, got 'roof'")


# ---------------------------------------------------------------------------- serial line
def test_serial_line_bounds():
    body = "RVD,0,1," + "9" * 400
    with pytest.raises(ValueError, match="characters"):
        parse_line(f"${body}*{_cs(body)}")
    body = "RVD,0,1000000000,5"
    with pytest.raises(ValueError, match="1..100 samples"):
        parse_line(f"${body}*{_cs(body)}", max_samples=100)
    for body in ("RVH,1e300,0,ch0", "RVH,100,inf,ch0", "RVH,100,0,a|a", "RVD,-1,1,5", "RVD,0,1,99999999999"):
        with pytest.raises(ValueError):
            parse_line(f"${body}*{_cs(body)}")
    with pytest.raises(ValueError, match="n = 101: expected 1..100"):
        parse_line(data_line(0, np.zeros((1, 101), dtype=int)), max_samples=100)
    assert parse_line(data_line(0, np.zeros((1, 100), dtype=int)), max_samples=100)[0] == "D"


def _cs(body):
    x = 0
    for ch in body:
        x ^= ord(ch)
    return f"{x:02X}"


def test_serial_stream_survives_hostile_lines_through_a_pty(tmp_path):
    master, slave = os.openpty()
    p = tmp_path / "ser.yaml"
    p.write_text(f"""device: adc
chunk_s: 0.05
backend: {{type: serial, port: {os.ttyname(slave)}, baud: 921600}}
sensors:
  - id: adc1
    kind: geophone
    axes: [{{axis: z, channel: ch0, calibration: {{input: geophone, volts_per_count: 1.0e-6, sensitivity: 28.8}}}}]
""")
    acq = Acquisition(load_device_config(p))
    acq.start()
    os.set_blocking(master, False)
    fs, t0 = 1000.0, round(time.time() - 100.0)
    blocks = {k: (np.arange(50) + 100 * k).reshape(1, 50) for k in range(8)}
    chunks = []

    def send(data):
        """Write to the pty, letting the driver read whenever the pty's buffer is full."""
        data = data.encode() if isinstance(data, str) else data
        while data:
            try:
                data = data[os.write(master, data):]
            except BlockingIOError:
                chunks.extend(acq.step(0.01))

    try:
        send(header_line(fs, t0, ["ch0"]))
        for k in range(8):
            if k == 3:
                send(frame("RVD,150,1," + "9" * 400))          # a huge count
                send(frame("RVD,150,100000000,5"))             # a huge n
                send(header_line(fs, 1e12, ["ch0"]))           # a clock gone mad ...
                send(data_line(150, blocks[k]))                # ... its data dropped: future
                send(header_line(fs, t0, ["ch0"]))             # the clock again
                send(b"$" + b"7" * 40_000 + b"\n")             # a line far longer than any record
            send(data_line(50 * k, blocks[k]))
            chunks += acq.step(0.01)
        chunks += _drain(acq, 8 - len(chunks), timeout_s=2.0)
    finally:
        acq.stop()
        os.close(master)
        os.close(slave)
    assert [c.sequence for c in chunks] == list(range(8))
    for k, c in enumerate(chunks):
        assert c.t0_s == pytest.approx(t0 + 0.05 * k, abs=1e-9) and c.flags == 0
        assert np.allclose(c.samples, blocks[k] * 1e-6 / 28.8, rtol=1e-12)
    cnt = acq.backend.counters
    assert cnt.malformed == 3 and cnt.dropped == {"time_future": 1}


# ---------------------------------------------------------------------------- devices that cannot start
def test_missing_serial_device_at_start_is_a_device_error(tmp_path):
    master, slave = os.openpty()
    name = os.ttyname(slave)
    p = tmp_path / "ser.yaml"
    p.write_text(f"device: adc\nbackend: {{type: serial, port: {name}}}\nsensors:\n  - id: a\n    kind: geophone\n"
                 "    axes: [{axis: z, channel: ch0, calibration: {input: geophone}}]\n")
    cfg = load_device_config(p)
    os.close(slave)
    os.close(master)    # the device is gone between load and start
    if os.path.exists(name):
        pytest.skip("the pty's device node is still there")
    with pytest.raises(DeviceError) as err:
        Acquisition(cfg).start()
    assert f"{p}: field 'backend.port': cannot open serial device {name}" in str(err.value)


def _file_yaml(tmp_path, record, channels=("z",), name="f.yaml", pace="fast", loop=False):
    axes = "\n".join(f"      - {{axis: a{i}, channel: {c}, calibration: {{input: velocity}}}}"
                     for i, c in enumerate(channels))
    p = tmp_path / name
    p.write_text(f"device: d\nchunk_s: 0.1\nbackend: {{type: file, path: {record}, pace: {pace}, "
                 f"loop: {str(loop).lower()}}}\nsensors:\n  - id: s\n    kind: geophone\n    axes:\n{axes}\n")
    return p


def test_file_channel_not_in_the_data_is_an_error_naming_both(tmp_path):
    rec = tmp_path / "r.csv"
    rec.write_text("time,z,x\n" + "".join(f"{i / 100},{i},{-i}\n" for i in range(50)))
    with pytest.raises(DeviceError) as err:
        Acquisition(load_device_config(_file_yaml(tmp_path, rec, channels=("z", "y")))).start()
    assert str(err.value) == (f"{tmp_path / 'f.yaml'}: field 'sensors[0].axes[1].channel': channel 'y' is not in "
                              f"{rec}; its channels: x, z")


def test_file_backend_uses_the_validated_reader(tmp_path):
    from scipy.io import wavfile
    # CSV whose first column is not time
    bad = tmp_path / "bad.csv"
    bad.write_text("z,x\n" + "".join(f"{i},{i}\n" for i in range(10)))
    with pytest.raises(DeviceError, match=r"field 'backend.path'.*line 1: expected a header 'time"):
        Acquisition(load_device_config(_file_yaml(tmp_path, bad))).start()
    # WAV cut to 30 bytes
    w = tmp_path / "w.wav"
    wavfile.write(w, 200, (np.arange(400) % 256).astype(np.uint8))
    cut = tmp_path / "cut.wav"
    cut.write_bytes(w.read_bytes()[:30])
    with pytest.raises(DeviceError) as err:
        Acquisition(load_device_config(_file_yaml(tmp_path, cut, channels=("ch0",)))).start()
    assert "\n" not in str(err.value) and f"{cut}: not a readable WAV file" in str(err.value)
    # 8-bit WAV: unsigned, 128 is zero; full scale 128
    b = FileBackend(w, pace="fast", block_s=1.0)
    b.start()
    got = np.concatenate([blk.values for blk in b.poll(0.0)])
    assert np.array_equal(got, ((np.arange(400) % 256) - 128) / 128.0)


# ---------------------------------------------------------------------------- replay resumes after a restart
def _record(tmp_path, n=5000, fs=200.0):
    """25 s at 200 Hz, sample i = i (a fast replay hands out 10 s per step)."""
    rec = tmp_path / "r.csv"
    t = np.arange(n) / fs
    rec.write_text("time,z\n" + "".join(f"{ti:.6f},{i}\n" for i, ti in enumerate(t)))
    return rec


def test_a_restarted_replay_resumes_where_it_stopped(tmp_path):
    rec = _record(tmp_path)
    cfg = load_device_config(_file_yaml(tmp_path, rec))
    state = tmp_path / "state" / "drv.json"
    a = Acquisition(cfg, state_path=str(state))
    a.start()
    first = a.step(0.0)
    a.stop()            # a clean stop: the state covers every chunk handed out
    saved = json.loads(state.read_text())
    end = first[-1].t0_s + first[-1].samples.shape[1] / 200.0
    assert 0 < end < 25.0
    assert saved["resume_stamp_s"] == pytest.approx(end) and saved["size"] == rec.stat().st_size
    b = Acquisition(cfg, state_path=str(state))
    b.start()
    assert b.resumed_at_s == pytest.approx(end)
    rest = []
    while not b.backend.finished:
        rest += b.step(0.0)
    b.stop()
    values = np.concatenate([c.samples[0] for c in first + rest])
    assert np.array_equal(values, np.arange(5000.0))          # every sample once, in order
    stamps = [c.t0_s for c in first + rest]
    assert np.all(np.diff(stamps) > 0) and rest[0].t0_s == pytest.approx(end)


def test_a_killed_replay_repeats_at_most_what_was_not_saved_yet(tmp_path):
    rec = _record(tmp_path)
    cfg = load_device_config(_file_yaml(tmp_path, rec))
    state = tmp_path / "drv.json"
    a = Acquisition(cfg, state_path=str(state), state_period_s=0.0)
    a.start()
    handed = [a.step(0.0), a.step(0.0)]   # no stop(): SIGKILL after the second step's chunks were published
    b = Acquisition(cfg, state_path=str(state))
    b.start()
    last_saved = handed[0][-1]
    assert b.resumed_at_s == pytest.approx(last_saved.t0_s + last_saved.samples.shape[1] / 200.0)
    assert b.step(0.0)[0].t0_s == pytest.approx(handed[1][0].t0_s)   # the unsaved step comes again


def test_state_of_another_file_version_replays_from_the_start(tmp_path):
    rec = _record(tmp_path, n=500)
    cfg = load_device_config(_file_yaml(tmp_path, rec))
    state = tmp_path / "drv.json"
    a = Acquisition(cfg, state_path=str(state))
    a.start()
    while not a.backend.finished:
        a.step(0.0)
    a.stop()
    os.utime(rec, ns=(rec.stat().st_atime_ns, rec.stat().st_mtime_ns + 1_000_000_000))   # the file changed
    b = Acquisition(cfg, state_path=str(state))
    b.start()
    assert b.resumed_at_s is None and "another file or version" in b.state_note
    assert b.step(0.0)[0].t0_s == 0.0
    state.write_text("{not json")
    c = Acquisition(cfg, state_path=str(state))
    c.start()
    assert c.resumed_at_s is None and "unreadable" in c.state_note


def test_resumed_realtime_pace_continues_from_the_file_time(tmp_path):
    rec = _record(tmp_path)
    now = [100.0]
    be = FileBackend(rec, pace="realtime", block_s=0.1, clock=lambda: now[0])
    be.start()
    be.seek(1.2)
    assert be.poll(0.0) == []                 # nothing is due at the resume instant
    now[0] += 0.25                            # 0.25 s later: file time 1.45 s is due
    blocks = be.poll(0.0)
    assert [blk.t0_s for blk in blocks] == pytest.approx([1.2, 1.3])
    assert np.array_equal(blocks[0].values, np.arange(240.0, 260.0))


# ---------------------------------------------------------------------------- the node: exit code 2, one line
def test_sensor_driver_that_cannot_start_exits_2_with_one_line(ros_env, tmp_path):
    port = _free_port()
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", port))
    rec = tmp_path / "r.csv"
    rec.write_text("time,z\n0,1\n0.01,2\n0.02,3\n")
    cases = [(_udp_yaml(tmp_path, port), f"UDP port {port} on 127.0.0.1 is already in use"),
             (_file_yaml(tmp_path, rec, channels=("q",)), "channel 'q' is not in")]
    try:
        for sens, expected in cases:
            r = subprocess.run([sys.executable, "-m", "nodes.sensor_driver", "--ros-args", "-p",
                                f"sensors_file:={sens}"], env=ros_env, cwd=ROOT, capture_output=True, text=True,
                               timeout=60)
            assert r.returncode == 2, r.stderr
            lines = [x for x in r.stderr.splitlines() if x.strip()]
            assert len(lines) == 1 and expected in lines[0] and str(sens) in lines[0], r.stderr
    finally:
        busy.close()


def test_os_drops_and_dropped_datagrams_are_on_diagnostics(ros_env, tmp_path):
    """A burst the driver cannot read in time: /diagnostics carries the kernel's count
    (os_dropped_datagrams) with a WARN, and the per-reason counter of a future datagram."""
    from tests.conftest import start, stop
    port = _free_port()
    sens = _udp_yaml(tmp_path, port)
    from tests.helpers.waits import echo_to_file, wait_for
    diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
    drv = start(["-m", "nodes.sensor_driver", "--ros-args", "-p", f"sensors_file:={sens}"], ros_env)
    name = "railvib device shake"
    try:
        # the driver is up and the echo has its status (diagnostics are volatile)
        seen.wait_status(name, alive=(drv, diag))
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        tx.sendto(_datagram(1e300, np.zeros(25)), ("127.0.0.1", port))
        msg = _datagram(time.time() - 100.0, np.zeros(25))
        for _ in range(60_000):
            tx.sendto(msg, ("127.0.0.1", port))
        # the driver has read what the kernel kept: its count of packets stays the same for a status
        mark = seen.mark()
        wait_for(lambda: (lambda st: len(st) >= 2 and st[-1][2]["packets"] == st[-2][2]["packets"])(
            seen.statuses(name, mark)), what="the driver's last packet of the burst", alive=(drv,))
        tx.sendto(msg, ("127.0.0.1", port))   # carries the final drop count
        try:
            seen.wait_status(name, lambda _l, _m, v: int(v["packets"]) + int(v["os_dropped_datagrams"]) >= 60_002,
                             after=mark, alive=(drv,))
        except AssertionError:
            pass   # asserted below
        tx.close()
    finally:
        stop(drv)
        stop(diag)
    dev = [s for m in seen.messages("/diagnostics") for s in m["status"] if s["name"] == name]
    vals = {kv["key"]: kv["value"] for kv in dev[-1]["values"]}
    assert int(vals["os_dropped_datagrams"]) > 0
    assert int(vals["packets"]) + int(vals["os_dropped_datagrams"]) == 60_002
    assert vals["dropped_time_future"] == "1"
    assert any(s["level"] == 1 and "dropped by the OS" in s["message"] for s in dev), [(s["level"], s["message"]) for s in dev]


def test_a_campaign_passes_state_path_to_the_driver(tmp_path):
    from railvib.campaign import load_campaign
    rec = _record(tmp_path, n=100)
    sens = _file_yaml(tmp_path, rec)
    camp = tmp_path / "c.yaml"
    camp.write_text(f"campaign: c\nnodes:\n  - name: drv\n    node: sensor_driver\n"
                    f"    params: {{sensors_file: {sens.name}, state_path: {tmp_path / 'drv.json'}}}\n")
    (spec,) = load_campaign(camp).nodes
    assert spec.params["state_path"] == str(tmp_path / "drv.json")
    camp.write_text(f"campaign: c\nnodes:\n  - name: drv\n    node: sensor_driver\n"
                    f"    params: {{sensors_file: {sens.name}, state_path: 3}}\n")
    with pytest.raises(ConfigError, match="state_path"):
        load_campaign(camp)


def _stream(guard, clock, blocks):
    """Feed (host time, block) pairs; the blocks that passed."""
    out = []
    for host, blk in blocks:
        clock[0] = host
        out += guard.check(blk)
    return out


def test_a_jump_of_the_senders_clock_is_re_stamped_and_flagged_not_lost():
    """Issue 23 item 6: a Shake's 0.25 s blocks arriving in real time; its clock steps +5 s for 10 s (40
    blocks) and back. Every block is kept, on the stream's own clock (continuous stamps), and the jump
    counted (clock_jumps 1, WARN); before, the 40 were kept 5 s wrong and the next 20 good ones dropped."""
    from railvib.acquisition.backends.base import BackendCounters, RawBlock, TimeGuard
    clock = [0.0]
    cnt = BackendCounters()
    g = TimeGuard(cnt, max_future_s=60.0, host_clock=lambda: clock[0], sender_clock=True)
    t0, d = 1000.0, 0.25
    blocks = []
    for k in range(120):
        offset = 5.0 if 40 <= k < 80 else 0.0
        blocks.append((t0 + (k + 1) * d + 0.01, RawBlock("EHZ", t0 + k * d + offset, 100.0, np.full(25, float(k)))))
    passed = _stream(g, clock, blocks)
    assert [b.values[0] for b in passed] == list(range(120))                # every block, in order
    assert [b.t0_s for b in passed] == pytest.approx([t0 + k * d for k in range(120)])
    assert cnt.clock_jumps == 1 and not cnt.dropped
    assert "sender's clock is back" in cnt.last_error or "jumped by +5.000 s" in cnt.last_error


def test_a_real_gap_stays_a_gap_and_a_fast_replay_is_not_judged_by_the_host_clock():
    from railvib.acquisition.backends.base import BackendCounters, RawBlock, TimeGuard
    t0, d = 1000.0, 0.25
    # 2 s of datagrams lost in transport, the host clock advancing with them: the gap is kept
    clock = [0.0]
    cnt = BackendCounters()
    g = TimeGuard(cnt, host_clock=lambda: clock[0], sender_clock=True)
    ks = [k for k in range(60) if not 20 <= k < 28]
    passed = _stream(g, clock, [(t0 + (k + 1) * d + 0.01, RawBlock("EHZ", t0 + k * d, 100.0, np.zeros(25)))
                                for k in ks])
    assert [b.t0_s for b in passed] == pytest.approx([t0 + k * d for k in ks]) and cnt.clock_jumps == 0
    # a replay far faster than real time (the host clock nearly still): a jump is the data's, not a clock's
    clock = [5000.0]
    cnt = BackendCounters()
    g = TimeGuard(cnt, host_clock=lambda: clock[0], sender_clock=True)
    passed = _stream(g, clock, [(5000.0 + 1e-4 * k, RawBlock("EHZ", t0 + k * d + (5.0 if k >= 30 else 0.0), 100.0,
                                                               np.zeros(25))) for k in range(60)])
    assert cnt.clock_jumps == 0 and passed[-1].t0_s == pytest.approx(t0 + 59 * d + 5.0)
