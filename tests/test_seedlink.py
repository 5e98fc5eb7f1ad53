"""The SeedLink backend (issue 12, item 1) against a SeedLink v3 server in the test
(tests/helpers/seedlink_server.py: ObsPy writes its 512-byte miniSEED records): a known sine of
counts arrives as m/s with the records' own stamps, a dropped connection comes back with the gap
flagged and the status counted, a stream the server lacks is reported, and end to end over DDS."""
import json
import math
import socket
import time

import numpy as np
import pytest

from railvib.acquisition.chunker import FLAG_GAP
from railvib.acquisition.config import load_device_config
from railvib.acquisition.driver import Acquisition
from railvib.config import ConfigError

pytest.importorskip("obspy")
from tests.helpers.seedlink_server import SAMPLES_PER_RECORD, SeedLinkServer, sine_counts  # noqa: E402

COUNTS_PER_M_S = 1.0e9   # the calibration of the tests: 1 count = 1 nm/s
FS = 200.0
CH_Z, CH_N = "XX.STA01.00.HHZ", "XX.STA01.00.HHN"


def _yaml(tmp_path, port, channels=(CH_Z, CH_N), extra=""):
    axes = ", ".join(f"{{axis: {a}, channel: {c}, calibration: {{input: geophone, volts_per_count: 1.0, "
                     f"sensitivity: {COUNTS_PER_M_S}}}}}" for a, c in zip("zyx", channels))
    p = tmp_path / "sl.yaml"
    p.write_text(f"""device: digitizer
chunk_s: 0.25
silence_timeout_s: 1.5
backend: {{type: seedlink, host: 127.0.0.1, port: {port}, network_timeout_s: 2{extra}}}
sensors:
  - id: geo
    kind: geophone
    axes: [{axes}]
""")
    return p


def _run(acq, until, timeout_s=15.0):
    out = []
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end and not until(out):
        out += acq.step(0.05)
    return out


def _expected(server, t0_s, n):
    """The server's sine at the samples of a chunk starting at t0_s [m/s]."""
    k0 = round((t0_s - server.t_origin) * FS)
    assert abs((t0_s - server.t_origin) * FS - k0) < 1e-3   # on the server's sample grid
    return sine_counts(np.arange(k0, k0 + n), server.amp, server.f_hz, FS) / COUNTS_PER_M_S


@pytest.mark.parametrize("encoding", ["STEIM2", "INT32"])
def test_known_sine_arrives_in_m_s_with_the_records_stamps(tmp_path, encoding):
    srv = SeedLinkServer([CH_Z, CH_N], FS, encoding=encoding)
    acq = Acquisition(load_device_config(_yaml(tmp_path, srv.port)))
    acq.start()
    try:
        chunks = _run(acq, lambda out: len(out) >= 8)
    finally:
        acq.stop()
        srv.close()
    assert len(chunks) >= 8
    first_record = min(srv.sent[CH_Z][0], srv.sent[CH_N][0])
    assert chunks[0].t0_s == pytest.approx(srv.t_origin + first_record / FS, abs=1e-6)
    for i, c in enumerate(chunks):
        assert c.sequence == i and c.flags == 0 and c.samples.shape == (2, 50)
        if i:
            assert c.t0_s == pytest.approx(chunks[i - 1].t0_s + 50 / FS, abs=1e-6)
        want = _expected(srv, c.t0_s, 50)
        np.testing.assert_allclose(c.samples[0], want, rtol=0, atol=1e-18)
        np.testing.assert_allclose(c.samples[1], want, rtol=0, atol=1e-18)
    assert np.max(np.abs(np.concatenate([c.samples[0] for c in chunks]))) == pytest.approx(1e-3, rel=1e-3)


def test_a_dropped_connection_comes_back_with_the_gap_flagged(tmp_path):
    srv = SeedLinkServer([CH_Z], FS)
    acq = Acquisition(load_device_config(_yaml(tmp_path, srv.port, channels=(CH_Z,))))
    acq.start()
    notes = acq.backend.counters.notes
    try:
        before = _run(acq, lambda out: len(out) >= 4)
        srv.drop(2.5)
        errors = set()

        def until(out):
            if acq.backend.counters.last_error:
                errors.add(acq.backend.counters.last_error)
            return any(c.flags & FLAG_GAP for c in out) and len(out) >= 6
        after = _run(acq, until, 20.0)
    finally:
        acq.stop()
        srv.close()
    chunks = before + after
    gap = [c for c in chunks if c.flags & FLAG_GAP]
    assert len(gap) == 1
    # the samples the server never sent while it was down: from the end of the last record before the
    # drop to the first record after it (indices from the server's own log)
    sent = srv.sent[CH_Z]
    jumps = [(a, b) for a, b in zip(sent, sent[1:]) if b - a != SAMPLES_PER_RECORD]
    assert len(jumps) == 1
    a, b = jumps[0]
    assert gap[0].gap_samples == b - (a + SAMPLES_PER_RECORD)
    assert gap[0].t0_s == pytest.approx(srv.t_origin + b / FS, abs=1e-6)
    for c in chunks:   # every sample still the server's
        np.testing.assert_allclose(c.samples[0], _expected(srv, c.t0_s, c.samples.shape[1]), rtol=0, atol=1e-18)
    assert [c.sequence for c in chunks] == list(range(len(chunks)))
    assert notes["reconnects"] == 1 and notes["connected"] is True and notes["connect_failures"] >= 1
    assert any("cannot connect" in e and "retry in" in e for e in errors), errors


def test_server_down_at_start_is_retried_with_growing_back_off(tmp_path):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()   # nothing listens there
    acq = Acquisition(load_device_config(_yaml(tmp_path, port, channels=(CH_Z,))))
    acq.start()   # a server that is down is not an error at start: the backend keeps trying
    c = acq.backend.counters
    retries = []
    try:
        t_end = time.monotonic() + 12
        while time.monotonic() < t_end and len(retries) < 3:
            acq.step(0.05)
            r = c.last_error.rsplit("retry in ", 1)[-1] if "retry in" in c.last_error else None
            if r and (not retries or retries[-1] != r):
                retries.append(r)
        assert retries[:3] == ["1 s", "2 s", "4 s"], retries
        assert c.notes["connected"] is False and c.notes["connect_failures"] >= 3
        srv = SeedLinkServer([CH_Z], FS, port=port)
        try:
            chunks = _run(acq, lambda out: len(out) >= 2, 20.0)
        finally:
            srv.close()
    finally:
        acq.stop()
    assert len(chunks) >= 2 and c.notes["connected"] is True


def test_a_stream_the_server_does_not_have_is_reported(tmp_path):
    srv = SeedLinkServer([CH_Z], FS)
    acq = Acquisition(load_device_config(_two_sensors(tmp_path, srv.port)))
    acq.start()
    try:
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end and not acq.backend.counters.notes["silent_streams"]:
            acq.step(0.05)
    finally:
        acq.stop()
        srv.close()
    c = acq.backend.counters
    assert c.notes["silent_streams"] == "XX.NOSTA.00.HHZ"
    assert "XX.NOSTA.00.HHZ" in c.last_error or "station not accepted" in c.last_error
    assert acq.chunkers["geo"].stats.chunks > 0 and acq.chunkers["other"].stats.chunks == 0


def _two_sensors(tmp_path, port):
    p = _yaml(tmp_path, port, channels=(CH_Z,))
    p.write_text(p.read_text() + f"""  - id: other
    kind: geophone
    axes: [{{axis: z, channel: XX.NOSTA.00.HHZ, calibration: {{input: geophone, volts_per_count: 1.0, sensitivity: 1.0}}}}]
""")
    return p


@pytest.mark.parametrize("channel,field", [("HHZ", "sensors[0].axes[0].channel"),
                                           ("XX.STA01.00.HHZZ", "sensors[0].axes[0].channel")])
def test_a_channel_that_is_not_a_seed_id_names_the_field(tmp_path, channel, field):
    with pytest.raises(ConfigError) as e:
        load_device_config(_yaml(tmp_path, 18000, channels=(channel,)))
    assert f"field '{field}'" in str(e.value) and "NET.STA.LOC.CHA" in str(e.value)


def test_a_bad_port_names_the_field(tmp_path):
    with pytest.raises(ConfigError, match=r"field 'backend.port'.*a TCP port 1..65535, got 70000"):
        load_device_config(_yaml(tmp_path, 70000))


def test_end_to_end_over_dds_with_a_drop(ros_env, tmp_path):
    """sensor_driver → /railvib/sensors/geo: the sine to float32 precision, stamps on the records'
    grid, sequences without a hole; the server drops once: a FLAG_GAP chunk, and /diagnostics says
    the device reconnected."""
    from tests.conftest import start, stop
    from tests.helpers.waits import echo_to_file, wait_for
    srv = SeedLinkServer([CH_Z, CH_N], FS)
    sens = _yaml(tmp_path, srv.port)
    # a file: a pipe would fill and stall the echo
    echo, seen = echo_to_file(ros_env, tmp_path / "echo.jsonl", "/railvib/sensors/geo", "/diagnostics")
    drv = start(["-m", "nodes.sensor_driver", "--ros-args", "-p", f"sensors_file:={sens}"], ros_env)
    dev = "railvib device digitizer"
    try:
        # chunks flow (1 s of them) and the echo has the device's status: then the server drops
        seen.wait_messages("/railvib/sensors/geo", 4, alive=(drv, echo))
        seen.wait_status(dev, alive=(drv, echo))
        srv.drop(2.0)
        # the device is down (ERROR), then back, and chunks come again after the gap
        seen.wait_status(dev, lambda _l, _m, v: v["connected"] == "False", alive=(drv, echo))
        seen.wait_status(dev, lambda _l, _m, v: v["connected"] == "True" and v["reconnects"] == "1",
                         after=seen.mark(), alive=(drv, echo))

        def gap_and_after():
            ms = seen.messages("/railvib/sensors/geo")
            k = next((i for i, c in enumerate(ms) if c["flags"] & FLAG_GAP), None)
            return k is not None and len(ms) >= max(10, k + 5)
        wait_for(gap_and_after, what="the gap chunk and 4 chunks after it", alive=(drv, echo))
    finally:
        stop(drv)
        stop(echo)
        srv.close()
    out = (tmp_path / "echo.jsonl").read_text()
    lines = [json.loads(x) for x in out.splitlines() if x.strip()]
    chunks = [x["msg"] for x in lines if x["topic"] == "/railvib/sensors/geo"]
    assert len(chunks) >= 10, out[-2000:]
    seqs = [c["sequence"] for c in chunks]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    gaps = [c for c in chunks if c["flags"] & FLAG_GAP]
    assert len(gaps) == 1 and gaps[0]["gap_samples"] > 0
    for c in chunks:
        t0 = c["header"]["stamp"]["sec"] + c["header"]["stamp"]["nanosec"] * 1e-9
        n = c["samples_per_axis"]
        want = _expected(srv, t0, n)
        got = np.asarray(c["samples"], dtype=np.float64).reshape(2, n)
        np.testing.assert_allclose(got[0], want, rtol=0, atol=1e-3 * 2 ** -23)
        np.testing.assert_allclose(got[1], want, rtol=0, atol=1e-3 * 2 ** -23)
    dev = [s for x in lines if x["topic"] == "/diagnostics" for s in x["msg"]["status"]
           if s["name"] == "railvib device digitizer"]
    vals = {kv["key"]: kv["value"] for kv in dev[-1]["values"]}
    down = [s for s in dev if {kv["key"]: kv["value"] for kv in s["values"]}["connected"] == "False"]
    assert down and all(s["level"] == 2 and "retry in" in s["message"] for s in down)   # ERROR while down
    assert vals["backend"] == "seedlink" and vals["reconnects"] == "1" and vals["connected"] == "True"
    assert vals["server"] == f"127.0.0.1:{srv.port}"


def test_stationxml_response_scales_the_stream_and_a_missing_channel_is_an_error(tmp_path):
    """1e9 counts per m/s in the StationXML: the server's 1e6-count sine is 1 mm/s; a StationXML
    without one of the streams stops the start naming backend.response_file."""
    from obspy import UTCDateTime
    from obspy.core.inventory import Channel, Inventory, Network, Station
    from obspy.core.inventory.response import InstrumentSensitivity, Response
    resp = Response(instrument_sensitivity=InstrumentSensitivity(COUNTS_PER_M_S, 10.0, "M/S", "COUNTS"))
    chan = Channel("HHZ", "00", 50.0, 7.0, 100.0, 0.0, sample_rate=FS, response=resp, start_date=UTCDateTime(2020, 1, 1))
    xml = tmp_path / "resp.xml"
    Inventory([Network("XX", [Station("STA01", 50.0, 7.0, 100.0, channels=[chan])])], source="t").write(
        str(xml), format="STATIONXML")
    srv = SeedLinkServer([CH_Z, CH_N], FS)
    try:
        p = _yaml(tmp_path, srv.port, channels=(CH_Z,), extra=f", response_file: {xml}")
        p.write_text(p.read_text().replace("{input: geophone, volts_per_count: 1.0, sensitivity: 1000000000.0}",
                                           "{input: velocity, unit: m/s}"))
        acq = Acquisition(load_device_config(p))
        acq.start()
        try:
            chunks = _run(acq, lambda out: len(out) >= 4)
        finally:
            acq.stop()
        assert len(chunks) >= 4
        for c in chunks:
            np.testing.assert_allclose(c.samples[0], _expected(srv, c.t0_s, 50), rtol=1e-12, atol=0)
        assert "1e+09 counts per m/s at 10 Hz" in acq.backend.counters.notes["response"]
        two = _yaml(tmp_path, srv.port, extra=f", response_file: {xml}")
        with pytest.raises(ConfigError) as e:
            Acquisition(load_device_config(two)).start()
        assert "field 'backend.response_file'" in str(e.value) and "no response for channel XX.STA01.00.HHN" in str(e.value)
    finally:
        srv.close()
