"""miniSEED and SAC files (issue 12, item 1): ``railvib analyze FILE.mseed|FILE.sac`` and the ``file``
backend, with the files' own time stamps and rates, gaps and overlaps reported, the StationXML
sensitivity applied. Every file is written by ObsPy here with known values."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from railvib.acquisition.backends.base import DeviceError
from railvib.acquisition.chunker import FLAG_GAP
from railvib.acquisition.config import load_device_config
from railvib.acquisition.driver import Acquisition
from railvib.io.tabular import RecordError, read_seismic
from tests.conftest import ROOT

obspy = pytest.importorskip("obspy")
from obspy import Stream, Trace, UTCDateTime  # noqa: E402

T0 = UTCDateTime("2026-03-01T10:00:00")
VDB_REF_M_S = 2.54e-8   # 1 µin/s


def _trace(values, fs, start, cha="HHZ", sta="STA01", loc="00"):
    tr = Trace(np.asarray(values))
    tr.stats.update({"network": "XX", "station": sta, "location": loc, "channel": cha, "sampling_rate": fs,
                     "starttime": start})
    return tr


def _sine(amp, f, fs, n):
    return amp * np.sin(2 * math.pi * f * np.arange(n) / fs)


def _analyze(path, *extra):
    return subprocess.run([sys.executable, "-m", "railvib.cli", "analyze", str(path), *extra], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("fmt,suffix", [("MSEED", ".mseed"), ("SAC", ".sac")])
def test_analyze_json_of_a_known_sine(tmp_path, fmt, suffix):
    """A 10 Hz sine of 2 mm/s at 1000 Hz: a sample falls on every crest, so PPV is 2 mm/s exactly;
    a 1 s window holds 10 periods, so the VdB is 20 lg((A/√2) / 1 µin/s)."""
    amp_mm_s, fs, n = 2.0, 1000.0, 10_000
    p = tmp_path / f"rec{suffix}"
    Stream([_trace(_sine(amp_mm_s, 10.0, fs, n), fs, T0)]).write(str(p), format=fmt)
    r = _analyze(p, "--json", "--unit", "mm/s")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    ch = rep["channels"]["XX.STA01.00.HHZ"]
    assert ch["ppv_mm_s"] == pytest.approx(amp_mm_s, rel=1e-6)
    assert ch["dominant_frequency_hz"] == pytest.approx(10.0, rel=0.02)
    vdb = 20 * math.log10(amp_mm_s * 1e-3 / math.sqrt(2) / VDB_REF_M_S)
    assert ch["vdb_max"] == pytest.approx(vdb, abs=0.01)
    assert rep["sample_rate_hz"] == pytest.approx(fs)
    assert rep["duration_s"] == pytest.approx(n / fs)
    assert any("values taken as mm/s" in w for w in rep["warnings"])


def _gapped_overlapped(tmp_path, fs=200.0):
    """Trace a: 0–2 s (ramp 0..399); b: 3–5 s (gap of 1 s = 200 samples); c: 4.5–6 s, overlapping b by
    0.5 s (100 samples) with other values. Returns the path and the expected samples after b."""
    a = np.arange(400, dtype=np.int32)
    b = 1000 + np.arange(400, dtype=np.int32)
    c = 5000 + np.arange(300, dtype=np.int32)
    p = tmp_path / "gapped.mseed"
    Stream([_trace(a, fs, T0), _trace(b, fs, T0 + 3.0), _trace(c, fs, T0 + 4.5)]).write(
        str(p), format="MSEED", reclen=512, encoding="STEIM2")
    return p, a, b, c


def test_gaps_and_overlaps_are_reported_and_the_first_data_kept(tmp_path):
    p, a, b, c = _gapped_overlapped(tmp_path)
    segs, problems = read_seismic(p)
    s = segs["XX.STA01.00.HHZ"]
    assert [g.t0_s for g in s] == [T0.timestamp, T0.timestamp + 3.0]
    assert [g.values.size for g in s] == [400, 400 + 200]          # c's first 100 samples dropped
    np.testing.assert_array_equal(s[1].values, np.concatenate([b, c[100:]]))
    gap = [x for x in problems if "gap of" in x]
    over = [x for x in problems if "overlap of" in x]
    assert len(gap) == 1 and "gap of 1 s (200 samples)" in gap[0] and "2026-03-01T10:00:02.000Z" in gap[0]
    assert len(over) == 1 and "overlap of 0.5 s" in over[0] and "100 later samples dropped" in over[0]


def test_analyze_refuses_a_gapped_file_in_one_line_and_names_the_way(tmp_path):
    p, *_ = _gapped_overlapped(tmp_path)
    r = _analyze(p, "--json")
    assert r.returncode == 2
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "gap of 1 s" in lines[0] and "sensors file" in lines[0], r.stderr


def _sensors(tmp_path, rec, cal="{input: velocity, unit: m/s}", extra="", channel="XX.STA01.00.HHZ"):
    y = tmp_path / "dev.yaml"
    y.write_text(f"""device: recorder
chunk_s: 0.25
backend: {{type: file, path: {rec}, pace: fast{extra}}}
sensors:
  - id: geo
    kind: geophone
    axes: [{{axis: z, channel: {channel}, calibration: {cal}}}]
""")
    return y


def _chunks(cfg_path):
    acq = Acquisition(load_device_config(cfg_path))
    acq.start()
    out = []
    while not acq.backend.finished:
        out += acq.step(0.0)
    return acq, out


def test_file_backend_plays_the_own_stamps_and_a_gap_becomes_a_flagged_chunk(tmp_path):
    """Counts through a geophone calibration (1 count = 1e-9 m/s): chunks stamped with the file's
    epoch time, the 1 s gap a FLAG_GAP chunk of 200 missing samples, the overlap's first data kept."""
    p, a, b, c = _gapped_overlapped(tmp_path)
    acq, chunks = _chunks(_sensors(tmp_path, p, "{input: geophone, volts_per_count: 1.0e-9, sensitivity: 1.0}"))
    assert chunks[0].t0_s == pytest.approx(T0.timestamp, abs=1e-6)
    assert all(c_.fs_hz == 200.0 for c_ in chunks)
    gap = [c_ for c_ in chunks if c_.flags & FLAG_GAP]
    assert len(gap) == 1 and gap[0].gap_samples == 200 and gap[0].t0_s == pytest.approx(T0.timestamp + 3.0, abs=1e-6)
    v = np.concatenate([c_.samples[0] for c_ in chunks])
    np.testing.assert_allclose(v, np.concatenate([a, b, c[100:]]) * 1e-9, rtol=1e-12)
    n = acq.backend.counters.notes
    assert n["gaps"] == 1 and n["overlaps"] == 1 and "gap of 1 s" in n["file_problems"]


def test_analyze_of_a_sensors_file_on_a_gapped_file_lists_gaps_and_overlaps(tmp_path):
    p, *_ = _gapped_overlapped(tmp_path)
    r = _analyze(_sensors(tmp_path, p), "--json", "--allow-low-rate")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert any("gap of 1 s (200 samples)" in w for w in rep["warnings"])
    assert any("overlap of 0.5 s" in w for w in rep["warnings"])


def _inventory(path, sens_counts_per_m_s=4.0e8, cha="HHZ", units="M/S"):
    from obspy.core.inventory import Channel, Inventory, Network, Station
    from obspy.core.inventory.response import InstrumentSensitivity, Response
    resp = Response(instrument_sensitivity=InstrumentSensitivity(sens_counts_per_m_s, 10.0, units, "COUNTS"))
    ch = Channel(cha, "00", 50.0, 7.0, 100.0, 0.0, sample_rate=200.0, response=resp,
                 start_date=UTCDateTime("2020-01-01"))
    inv = Inventory([Network("XX", [Station("STA01", 50.0, 7.0, 100.0, channels=[ch])])], source="railvib test")
    inv.write(str(path), format="STATIONXML")
    return path


def test_stationxml_sensitivity_turns_counts_into_m_s(tmp_path):
    """counts = v / (1 / 4e8): a 1 mm/s sine comes out as 1 mm/s (int32 rounding: 1.25e-9 m/s)."""
    fs, n = 200.0, 2000
    v = _sine(1e-3, 5.0, fs, n)
    counts = np.round(v * 4.0e8).astype(np.int32)
    p = tmp_path / "counts.mseed"
    Stream([_trace(counts, fs, T0)]).write(str(p), format="MSEED", reclen=512, encoding="STEIM2")
    inv = _inventory(tmp_path / "resp.xml")
    acq, chunks = _chunks(_sensors(tmp_path, p, extra=f", response_file: {inv}"))
    got = np.concatenate([c_.samples[0] for c_ in chunks])
    np.testing.assert_allclose(got, counts / 4.0e8, rtol=1e-12)
    assert np.max(np.abs(got - v)) <= 0.5 / 4.0e8 + 1e-15
    assert "4e+08 counts per m/s at 10 Hz" in acq.backend.counters.notes["response"]


def test_stationxml_without_the_channel_or_with_another_unit_is_a_device_error(tmp_path):
    p = tmp_path / "c.mseed"
    Stream([_trace(np.zeros(400, dtype=np.int32), 200.0, T0)]).write(str(p), format="MSEED")
    inv = _inventory(tmp_path / "resp.xml", cha="HHN")
    acq = Acquisition(load_device_config(_sensors(tmp_path, p, extra=f", response_file: {inv}")))
    with pytest.raises(DeviceError) as e:
        acq.start()
    msg = str(e.value)
    assert "field 'backend.response_file'" in msg and "no response for channel XX.STA01.00.HHZ" in msg
    assert "it has: XX.STA01.00.HHN" in msg and str(tmp_path / "dev.yaml") in msg
    acc = _inventory(tmp_path / "acc.xml", units="M/S**2")
    acq = Acquisition(load_device_config(_sensors(tmp_path, p, extra=f", response_file: {acc}")))
    with pytest.raises(DeviceError, match=r"sensors\[0\]\.axes\[0\]\.calibration.*expected calibration "
                                          r"\{input: acceleration, unit: m/s\^2\}"):
        acq.start()


def test_a_channel_not_in_the_file_names_the_trace_ids(tmp_path):
    p = tmp_path / "c.sac"
    Stream([_trace(np.zeros(400), 200.0, T0)]).write(str(p), format="SAC")
    acq = Acquisition(load_device_config(_sensors(tmp_path, p, channel="XX.STA01.00.HHE")))
    with pytest.raises(DeviceError, match=r"channel 'XX.STA01.00.HHE' is not in .*its channels: XX.STA01.00.HHZ"):
        acq.start()


def test_epoch_s_is_refused_for_a_file_with_its_own_time(tmp_path):
    from railvib.config import ConfigError
    p = tmp_path / "c.mseed"
    Stream([_trace(np.zeros(400, dtype=np.int32), 200.0, T0)]).write(str(p), format="MSEED")
    with pytest.raises(ConfigError, match="backend.epoch_s"):
        load_device_config(_sensors(tmp_path, p, extra=", epoch_s: 5"))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 1023), flips=st.lists(st.tuples(st.integers(0, 1023), st.integers(0, 255)), max_size=8))
def test_a_damaged_minseed_file_is_a_record_error_or_data(tmp_path, cut, flips):
    """Truncated or bit-damaged records: read_seismic raises RecordError or returns finite data, nothing else."""
    import io
    buf = io.BytesIO()
    Stream([_trace(np.arange(600, dtype=np.int32), 200.0, T0)]).write(buf, format="MSEED", reclen=512,
                                                                       encoding="STEIM2")
    data = bytearray(buf.getvalue()[:cut + 1] if cut < 1023 else buf.getvalue())
    for i, v in flips:
        if i < len(data):
            data[i] = v
    p = tmp_path / "bad.mseed"
    p.write_bytes(bytes(data))
    try:
        segs, _ = read_seismic(p)
    except RecordError:
        return
    assert all(np.isfinite(g.values).all() for s in segs.values() for g in s)
