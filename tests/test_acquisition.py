"""Device side without ROS: parsers, calibration against closed forms, chunking with gaps and flags."""
import math
import pathlib

import numpy as np
import pytest

from railvib.acquisition.backends.file import FileBackend, load_table, regularise
from railvib.acquisition.backends.serial_line import data_line, header_line, parse_line
from railvib.acquisition.backends.udp_shake import parse_datagram
from railvib.acquisition.calibration import Calibration, ChannelCalibrator
from railvib.acquisition.chunker import FLAG_GAP, FLAG_INVALID, FLAG_RATE_CHANGE, Chunker
from railvib.acquisition.config import load_device_config
from railvib.config import ConfigError

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "hsr-station-vibration" / "events"


# ---------------------------------------------------------------------------- parsers
def test_shake_datagram_parses_and_rejects():
    ch, t0, counts = parse_datagram(b"{'EHZ', 1702461372.120, 312, 290, -15}")
    assert (ch, t0, list(counts)) == ("EHZ", 1702461372.12, [312, 290, -15])
    for bad in (b"{'EHZ' 1.0 3}", b"'EHZ', 1.0, 3", b"{EHZ, 1.0, 3}", b"{'EHZ', x, 3}", b"{'EHZ', 1.0}",
                b"\xff\xfe", b"{'EHZ', 1.0, 3.5}", b"{'EHZ', nan, 3}"):
        with pytest.raises(ValueError):
            parse_datagram(bad)


def test_serial_lines_round_trip_and_checksum():
    h = header_line(2048.0, 1700000000.5, ["ch0", "ch1"])
    assert parse_line(h) == ("H", (2048.0, 1700000000.5, ["ch0", "ch1"]))
    counts = np.array([[1, -2, 3], [40, 50, -60]])
    kind, (first, got) = parse_line(data_line(17, counts))
    assert kind == "D" and first == 17 and np.array_equal(got, counts)
    line = data_line(17, counts)
    corrupt = line.replace("40", "41")
    with pytest.raises(ValueError, match="checksum"):
        parse_line(corrupt)
    # NMEA checksum of a known sentence (XOR of the body), computed by hand: "GPGLL" → 0x..
    body = "RVD,0,1,5"
    x = 0
    for ch in body:
        x ^= ord(ch)
    assert parse_line(f"${body}*{x:02X}")[0] == "D"


# ---------------------------------------------------------------------------- calibration
def _steady_gain(cal, f, fs=2048.0, amp=1.0):
    t = np.arange(int(20 * fs)) / fs
    x = amp * np.sin(2 * np.pi * f * t)
    y = ChannelCalibrator(cal, fs)(x)
    tail = slice(int(10 * fs), None)
    return np.sqrt(2 * np.mean(y[tail] ** 2))


@pytest.mark.parametrize("f", [2.0, 5.0, 20.0])
def test_accelerometer_integration_is_one_over_omega_above_the_highpass(f):
    cal = Calibration(input="acceleration", unit="m/s^2", integration_highpass_hz=0.5)
    hp = 1 / math.sqrt(1 + (0.5 / f) ** 4)  # 2-pole Butterworth high-pass magnitude
    assert _steady_gain(cal, f) == pytest.approx(hp / (2 * math.pi * f), rel=0.01)


def test_accelerometer_counts_to_m_s2():
    cal = Calibration(input="accelerometer", volts_per_count=1e-6, sensitivity=10.0)  # 10 V/g
    assert cal.scale() == pytest.approx(1e-6 / 10.0 * 9.80665)


@pytest.mark.parametrize("f", [1.0, 2.0, 4.5, 10.0, 40.0])
def test_geophone_correction_restores_the_velocity(f):
    """Counts of a 4.5 Hz geophone (response H(f) of standards.md) → corrected to a 1 Hz, ζ = 0.707 corner."""
    f0, zeta, f1 = 4.5, 0.56, 1.0
    r = f / f0
    h_geo = abs(r ** 2 / (1 - r ** 2 + 2j * zeta * r))
    r1 = f / f1
    h_target = abs(r1 ** 2 / (1 - r1 ** 2 + 2j * 0.70710678 * r1))
    cal = Calibration(input="geophone", volts_per_count=1.0, sensitivity=1.0, correct_response=True)
    # feed the geophone's output for a unit velocity sine: amplitude |H_geo|
    assert _steady_gain(cal, f, amp=h_geo) == pytest.approx(h_target, rel=0.01)


# ---------------------------------------------------------------------------- chunker
def test_chunker_cuts_exact_chunks_with_sample_clock_stamps():
    ch = Chunker("s", ["z"], chunk_s=0.05)
    fs = 1000.0
    out = []
    for k in range(10):  # blocks of 37 samples
        out += ch.push("z", 100.0 + 37 * k / fs, fs, np.arange(37 * k, 37 * (k + 1), dtype=float))
    assert [c.samples.shape[1] for c in out] == [50] * 7
    assert [c.t0_s for c in out] == pytest.approx([100.0 + 0.05 * i for i in range(7)])
    assert np.array_equal(np.concatenate([c.samples[0] for c in out]), np.arange(350.0))
    assert [c.sequence for c in out] == list(range(7))


def test_chunker_flags_a_gap_and_counts_it():
    ch = Chunker("s", ["z"], chunk_s=0.05)
    fs = 1000.0
    out = ch.push("z", 0.0, fs, np.zeros(120))
    out += ch.push("z", 0.150, fs, np.ones(100))  # 30 samples missing
    assert [c.samples.shape[1] for c in out] == [50, 50, 20, 50, 50]
    gap = out[3]
    assert gap.flags & FLAG_GAP and gap.gap_samples == 30 and gap.t0_s == pytest.approx(0.150)
    assert ch.stats.gaps == 1 and ch.stats.gap_samples == 30


def test_chunker_flags_nan_and_rate_change():
    ch = Chunker("s", ["x", "y"], chunk_s=0.01)
    v = np.zeros(10)
    v[3] = np.nan
    out = ch.push("x", 0.0, 1000.0, v) + ch.push("y", 0.0, 1000.0, np.zeros(10))
    assert len(out) == 1 and out[0].flags & FLAG_INVALID
    out = ch.push("x", 0.01, 500.0, np.zeros(5)) + ch.push("y", 0.01, 500.0, np.zeros(5))
    assert out[-1].flags & FLAG_RATE_CHANGE and ch.stats.rate_changes == 1


def test_chunker_pads_a_lagging_axis_with_nan():
    ch = Chunker("s", ["x", "y"], chunk_s=0.01)
    out = ch.push("x", 0.0, 1000.0, np.ones(20)) + ch.push("y", 0.0, 1000.0, np.ones(5))
    out += ch.push("y", 0.010, 1000.0, np.ones(10))  # y lost samples 5..9
    assert out[0].flags & FLAG_INVALID and np.isnan(out[0].samples[1, 5:]).all()
    assert not out[1].flags & FLAG_INVALID


# ---------------------------------------------------------------------------- file backend
def test_real_smartphone_record_is_regularised_honestly():
    path = SHARED / "clean_train_pass_015.npz"
    if not path.is_file():
        pytest.skip("shared data not present")
    t, ch = load_table(path)
    fs, segs, notes = regularise(t, ch)
    assert 98.0 < fs < 101.0                     # ~99.4 Hz, not the nominal 100
    assert notes["max_step_s"] > notes["min_step_s"]  # uneven steps were seen and reported
    n = sum(next(iter(d.values())).size for _, d in segs)
    assert abs(n - t.size) <= len(segs) + notes["gaps"] + 2
    # interpolation keeps every original sample value at the original times (to the jitter)
    t0, d = segs[0]
    k = 100
    assert d["az"][k] == pytest.approx(np.interp(t0 + k / fs, t, ch["az"]))


def test_file_backend_fast_replay_delivers_every_sample(tmp_path):
    fs = 1000.0
    t = np.arange(3000) / fs
    np.savez(tmp_path / "r.npz", time=t, z=np.sin(t))
    b = FileBackend(tmp_path / "r.npz", pace="fast", block_s=0.05)
    b.start()
    got = []
    while not b.finished:
        got += b.poll(0.0)
    assert sum(x.values.size for x in got) == 3000
    assert got[1].t0_s == pytest.approx(0.05)


def test_sensors_file_errors_name_the_field(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("device: d\nbackend: {type: udp, port: 9}\nsensors:\n  - id: 1bad\n    kind: geophone\n"
                 "    axes: [{axis: z, channel: EHZ, calibration: {input: geophone}}]\n")
    with pytest.raises(ConfigError, match=r"field 'sensors\[0\].id'"):
        load_device_config(p)
    p.write_text("device: d\nbackend: {type: udp, port: 9, baud: 3}\nsensors: []\n")
    with pytest.raises(ConfigError, match=r"field 'backend.baud'.*unknown field"):
        load_device_config(p)
    p.write_text("device: d\nbackend: {type: udp, port: 9}\nsensors:\n  - id: g\n    kind: geophone\n"
                 "    axes: [{axis: z, channel: EHZ, calibration: {input: geophone, sensitivity: -2}}]\n")
    with pytest.raises(ConfigError, match=r"'sensors\[0\].axes\[0\].calibration.sensitivity': expected a positive"):
        load_device_config(p)




def test_a_cut_wav_replayed_by_the_file_backend_says_so(tmp_path):
    """A WAV whose header states 10 s and whose file holds 0.98 s (cut, or still being written):
    the file backend replays the 0.98 s and puts the cut in its notes (/diagnostics: WARN), instead
    of reading it silently (issue 23 item 10)."""
    from scipy.io import wavfile
    path = tmp_path / "cut.wav"
    wavfile.write(path, 1000, (1000 * np.sin(np.arange(10000) / 10)).astype(np.int16))
    data = path.read_bytes()
    path.write_bytes(data[:44 + 2 * 980])
    b = FileBackend(path, pace="fast")
    b.start()
    assert "ends early" in b.counters.notes["file_problems"] and "0.98 s of 10 s" in b.counters.notes["file_problems"]
    assert b.counters.last_error.startswith(str(path))
    whole = tmp_path / "whole.wav"
    wavfile.write(whole, 1000, np.zeros(1000, dtype=np.int16))
    ok = FileBackend(whole, pace="fast")
    ok.start()
    assert "file_problems" not in ok.counters.notes and ok.counters.last_error == ""
