"""Property-based tests and a time-bounded fuzz run of every reader of outside bytes: the UDP
datagram parser, the serial line parser, the CSV/WAV/NPZ readers and the YAML loaders (sensors
files and railvib/config.py). On any bytes a reader returns or raises its documented error type
(a ValueError subclass with a message); valid input round-trips.

The fuzz budget per parser is ``RAILVIB_FUZZ_S`` seconds (default 1.5): hypothesis runs of 100
examples each, repeated with fresh random seeds until the budget is spent.
"""
import io
import math
import os
import time
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from railvib.acquisition.backends.base import BackendCounters, RawBlock, TimeGuard
from railvib.acquisition.backends.serial_line import LineError, data_line, frame, header_line, parse_line
from railvib.acquisition.backends.udp_shake import DatagramError, parse_datagram
from railvib.acquisition.config import load_device_config
from railvib.config import ConfigError, Fields, load_yaml
from railvib.io.tabular import RecordError, read_columns, read_record

BUDGET_S = float(os.environ.get("RAILVIB_FUZZ_S", "1.5"))
PROPS = settings(max_examples=150, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def fuzz_for(strategy, check, seconds=BUDGET_S) -> int:
    """Run ``check`` on examples of ``strategy`` for about ``seconds``; the number of examples."""
    n = [0]

    @settings(max_examples=100, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(strategy)
    def run(x):
        n[0] += 1
        check(x)

    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        run()
    return n[0]


def _message_of(exc_type, fn, *args):
    """fn(*args), or the message of an ``exc_type`` it raised; any other exception fails the test."""
    try:
        return fn(*args), None
    except exc_type as exc:
        assert str(exc).strip(), f"{exc_type.__name__} without a message"
        assert "\n" not in str(exc).strip(), f"a message of more than one line: {exc}"
        return None, str(exc)


# ---------------------------------------------------------------------------- UDP datagrams
_DG_TOKENS = st.sampled_from(["{", "}", "'", '"', ",", ", ", " ", "EHZ", "'EHZ'", "-", "+", "0", "1", "9" * 30,
                              "1e308", "1e309", "-1e400", "nan", "inf", ".", "0x1F", "1_000", "\x00", "\xe9",
                              "2147483648", "-2147483648", "1702461372.120"])
DATAGRAMS = st.one_of(
    st.binary(max_size=3000),
    st.lists(_DG_TOKENS, max_size=300).map(lambda t: "".join(t).encode("utf-8")),
    st.lists(_DG_TOKENS, max_size=300).map(lambda t: ("{'EHZ', " + "".join(t) + "}").encode("utf-8")),
)


def _check_datagram(data):
    got, _ = _message_of(DatagramError, parse_datagram, data, 100)
    if got is not None:
        ch, t0, counts = got
        assert isinstance(ch, str) and 1 <= len(ch) <= 32
        assert math.isfinite(t0)
        assert 1 <= counts.size <= 100 and np.all((counts >= -2 ** 31) & (counts <= 2 ** 31 - 1))


def test_fuzz_udp_datagram_parser():
    assert fuzz_for(DATAGRAMS, _check_datagram) > 0


@PROPS
@given(ch=st.text(alphabet="ABCDEHNZ0123456789", min_size=1, max_size=8),
       t0_ms=st.integers(0, 4_102_444_800_000),
       counts=st.lists(st.integers(-2 ** 31, 2 ** 31 - 1), min_size=1, max_size=100),
       quote=st.sampled_from("'\""), space=st.sampled_from(["", " ", "  "]))
def test_datagram_round_trip(ch, t0_ms, counts, quote, space):
    text = f"{{{quote}{ch}{quote},{space}{t0_ms / 1000:.3f}" + "".join(f",{space}{c}" for c in counts) + "}"
    got_ch, got_t0, got = parse_datagram(text.encode(), max_samples=100)
    assert got_ch == ch and got_t0 == float(f"{t0_ms / 1000:.3f}")
    assert got.tolist() == [float(c) for c in counts]


# ---------------------------------------------------------------------------- serial lines
_LINE_TOKENS = st.sampled_from(["$", "*", ",", "|", "RVH", "RVD", "0", "1", "5", "-3", "2048", "9" * 40, "1e300",
                                "nan", "inf", "ch0", "ch1", "\x00", "\xe9", "00", "FF", "\r"])


def _with_checksum(body):
    return frame(body).strip()   # a valid frame around any body: the parser's checks run past the checksum


LINES = st.one_of(
    st.text(max_size=2000),
    st.lists(_LINE_TOKENS, max_size=200).map("".join),
    st.lists(_LINE_TOKENS, max_size=200).map(lambda t: _with_checksum("".join(t))),
    st.lists(_LINE_TOKENS, max_size=200).map(lambda t: _with_checksum("RVD," + "".join(t))),
    st.lists(_LINE_TOKENS, max_size=200).map(lambda t: _with_checksum("RVH," + "".join(t))),
)


def _check_line(line):
    got, _ = _message_of(LineError, parse_line, line, 100)
    if got is not None:
        kind, payload = got
        if kind == "H":
            fs, t0, names = payload
            assert 0 < fs <= 1e6 and math.isfinite(t0) and len(set(names)) == len(names)
        else:
            first, counts = payload
            assert first >= 0 and counts.ndim == 2 and 1 <= counts.shape[1] <= 100
            assert np.all((counts >= -2 ** 31) & (counts <= 2 ** 31 - 1))


def test_fuzz_serial_line_parser():
    assert fuzz_for(LINES, _check_line) > 0


@PROPS
@given(fs=st.integers(1, 100_000), t0_us=st.integers(0, 4_102_444_800_000_000),
       names=st.lists(st.text(alphabet="abcxyz0123_", min_size=1, max_size=6), min_size=1, max_size=4, unique=True),
       first=st.integers(0, 2 ** 40), data=st.data())
def test_serial_round_trip(fs, t0_us, names, first, data):
    t0 = t0_us / 1e6
    kind, (got_fs, got_t0, got_names) = parse_line(header_line(float(fs), t0, names))
    assert kind == "H" and got_fs == fs and got_t0 == float(f"{t0:.6f}") and got_names == names
    n = data.draw(st.integers(1, 50))
    counts = np.array(data.draw(st.lists(st.lists(st.integers(-2 ** 31, 2 ** 31 - 1), min_size=n, max_size=n),
                                         min_size=len(names), max_size=len(names))))
    kind, (got_first, got) = parse_line(data_line(first, counts), max_samples=50)
    assert kind == "D" and got_first == first and np.array_equal(got, counts)


# ---------------------------------------------------------------------------- the time guard
@PROPS
@given(hostile=st.lists(st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                                  st.floats(-100.0, 100.0)), max_size=20),
       where=st.lists(st.integers(0, 39), max_size=20))
def test_time_guard_keeps_every_real_block_whatever_comes_between(hostile, where):
    """40 contiguous real blocks (0.25 s, t0 = 1000 s) with hostile blocks anywhere in between,
    at times off the real stream: every real block passes, in order, and nothing else."""
    cnt = BackendCounters()
    g = TimeGuard(cnt, max_future_s=60.0, host_clock=lambda: 1100.0)
    real = [RawBlock("z", 1000.0 + 0.25 * k, 100.0, np.full(25, k, dtype=float)) for k in range(40)]
    bad = {}
    for w, t in zip(where, hostile):
        t_abs = 1000.0 + t if abs(t) <= 100 else t
        if all(abs(t_abs - r.t0_s) > 0.01 for r in real):   # off the real sample grid
            bad.setdefault(w, []).append(RawBlock("z", t_abs, 100.0, np.zeros(25)))
    passed = []
    for k, r in enumerate(real):
        passed += g.check(r)
        for b in bad.get(k, []):
            passed += g.check(b)
    passed += g.check(RawBlock("z", 1010.0, 100.0, np.zeros(25)))   # the next real block releases a held one
    assert [b.t0_s for b in passed] == [r.t0_s for r in real] + [1010.0]
    assert sum(cnt.dropped.values()) + g.held() == sum(len(v) for v in bad.values())


# ---------------------------------------------------------------------------- CSV / WAV / NPZ
def _wav_bytes(dtype, n=40, channels=1, fs=200):
    from scipy.io import wavfile
    buf = io.BytesIO()
    rng = np.random.default_rng(1)
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        x = rng.integers(info.min, info.max, size=(n, channels), endpoint=True).astype(dtype)
    else:
        x = rng.standard_normal((n, channels)).astype(dtype)
    wavfile.write(buf, fs, x[:, 0] if channels == 1 else x)
    return buf.getvalue()


def _npz_bytes():
    buf = io.BytesIO()
    np.savez(buf, time=np.arange(20) / 10.0, z=np.arange(20.0))
    return buf.getvalue()


_VALID = {".wav": [_wav_bytes(np.uint8), _wav_bytes(np.int16, channels=2), _wav_bytes(np.int32),
                   _wav_bytes(np.float32)],
          ".npz": [_npz_bytes()],
          ".csv": [b"time,z,x\n0,1,2\n0.01,3,4\n0.02,5,6\n"]}


def _mutated(suffix):
    """Valid files of ``suffix`` cut, with bytes flipped or inserted: the readers' deep paths."""
    def mutate(args):
        base, cut, flips, insert = args
        b = bytearray(base[:cut] if cut else base)
        for pos, val in flips:
            if b:
                b[pos % len(b)] = val
        if insert:
            pos, blob = insert
            b[pos % (len(b) + 1):pos % (len(b) + 1)] = blob
        return bytes(b)
    return st.tuples(st.sampled_from(_VALID[suffix]), st.integers(0, 400),
                     st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=8),
                     st.none() | st.tuples(st.integers(0, 10_000), st.binary(max_size=40))).map(mutate)


_CSV_CELLS = st.sampled_from(["time", "t", "z", "x", "", " ", "0", "1", "-1", "0.01", "1e308", "1e309", "nan",
                              "inf", "\"", "\"a,b\"", "\x00", "\xe9", "time_s", "1_0"])
CSV_TEXT = st.lists(st.lists(_CSV_CELLS, max_size=5).map(",".join), max_size=30).map(
    lambda rows: "\n".join(rows).encode("utf-8"))


def _check_reader(tmp_dir, suffix):
    counter = [0]

    def check(data):
        counter[0] += 1
        p = tmp_dir / f"f{counter[0] % 7}{suffix}"
        p.write_bytes(data)
        got, _ = _message_of(RecordError, read_columns, p)
        if got is not None:
            t, names, values = got
            assert values.shape == (len(names), t.size) and np.isfinite(t).all() and np.isfinite(values).all()
        if suffix in (".csv", ".wav"):
            rec, _ = _message_of(RecordError, read_record, p, "m/s", 1.0)
            if rec is not None:
                assert rec.fs_hz > 0 and math.isfinite(rec.fs_hz) and np.isfinite(rec.v_m_s).all()
    return check


@pytest.mark.parametrize("suffix, strategy", [
    (".csv", st.one_of(st.binary(max_size=2000), CSV_TEXT, _mutated(".csv"))),
    (".wav", st.one_of(st.binary(max_size=2000), _mutated(".wav"))),
    (".npz", st.one_of(st.binary(max_size=2000), _mutated(".npz"))),
], ids=["csv", "wav", "npz"])
def test_fuzz_record_readers(tmp_path, suffix, strategy):
    assert fuzz_for(strategy, _check_reader(tmp_path, suffix)) > 0


@PROPS
@given(n=st.integers(2, 60), fs=st.sampled_from([100.0, 200.0, 1024.0, 2048.0]),
       names=st.lists(st.text(alphabet="abcxyz_0123", min_size=1, max_size=5), min_size=1, max_size=4, unique=True),
       data=st.data())
def test_csv_round_trip(tmp_path, n, fs, names, data):
    values = np.array(data.draw(st.lists(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=n, max_size=n),
                                         min_size=len(names), max_size=len(names))))
    p = tmp_path / "r.csv"
    t = np.arange(n) / fs
    p.write_text("time," + ",".join(names) + "\n"
                 + "".join(",".join(repr(float(x)) for x in (t[i], *values[:, i])) + "\n" for i in range(n)))
    got_t, got_names, got = read_columns(p)
    assert got_names == names and np.array_equal(got_t, t) and np.array_equal(got, values)
    assert read_record(p).fs_hz == pytest.approx(fs, rel=1e-9)


@PROPS
@given(bits=st.sampled_from([8, 16, 32]), channels=st.integers(1, 3), data=st.data())
def test_wav_round_trip_in_full_scale_units(tmp_path, bits, channels, data):
    from scipy.io import wavfile
    dtype = {8: np.uint8, 16: np.int16, 32: np.int32}[bits]
    info = np.iinfo(dtype)
    n = data.draw(st.integers(1, 50))
    x = np.array(data.draw(st.lists(st.lists(st.integers(info.min, info.max), min_size=channels, max_size=channels),
                                    min_size=n, max_size=n)), dtype=dtype)
    p = tmp_path / "r.wav"
    wavfile.write(p, 500, x if channels > 1 else x[:, 0])
    t, names, v = read_columns(p)
    zero, full = (128.0, 128.0) if bits == 8 else (0.0, 2.0 ** (bits - 1))
    assert names == [f"ch{i}" for i in range(channels)] and np.array_equal(t, np.arange(n) / 500.0)
    assert np.array_equal(v, (x.T.astype(np.float64) - zero) / full)


# ---------------------------------------------------------------------------- YAML: sensors files, config.py
_YAML_TOKENS = st.sampled_from(["device: d\n", "backend: ", "{type: udp, port: 8888}", "{type: serial, port: /dev/null}",
                                "{type: file, path: x.csv}", "{type: sim, world: w}", "sensors:\n", "  - id: g\n",
                                "    kind: geophone\n", "    location: roof\n", "    axes: ",
                                "[{axis: z, channel: EHZ, calibration: {input: geophone}}]\n", "[", "]", "{", "}",
                                ": ", "- ", "\n", "  ", "!!python/object:os.system ", "&a ", "*a ", "*b ", "~",
                                "99999", "-1", "1e400", ".nan", "'", "\"", "\t", "\x00", "\xe9", "chunk_s: ",
                                "silence_timeout_s: ", "port: ", "host: ", "max_samples: "])
YAML_TEXT = st.one_of(st.binary(max_size=1500),
                      st.lists(_YAML_TOKENS, max_size=60).map(lambda t: "".join(t).encode("utf-8")))


def test_fuzz_sensors_file_loader(tmp_path):
    counter = [0]

    def check(data):
        counter[0] += 1
        p = tmp_path / f"s{counter[0] % 7}.yaml"
        p.write_bytes(data)
        got, msg = _message_of(ConfigError, load_device_config, p)
        assert got is not None or str(p) in msg
    assert fuzz_for(YAML_TEXT, check) > 0


def test_fuzz_config_loaders(tmp_path):
    """railvib/config.py through its public functions: load_yaml, then every typed accessor."""
    counter = [0]

    def use_fields(data, p):
        f = Fields(data, p)
        for key in list(data)[:5]:
            for fn in (f.number, f.integer, f.string, f.boolean, f.mapping, f.items, f.strings):
                try:
                    fn(key)
                except ConfigError as exc:
                    assert str(p) in str(exc)

    def check(data):
        counter[0] += 1
        p = tmp_path / f"c{counter[0] % 7}.yaml"
        p.write_bytes(data)
        got, msg = _message_of(ConfigError, load_yaml, p)
        if got is None:
            assert str(p) in msg
            return
        use_fields(got, p)
    assert fuzz_for(YAML_TEXT, check) > 0


def _same_as_checked(data):
    """The fast path of parse_datagram gives what the field-by-field checks give, error or not."""
    from railvib.acquisition.backends.udp_shake import _parse_checked
    fast, fast_err = _message_of(DatagramError, parse_datagram, data, 100)
    ref, ref_err = _message_of(DatagramError, _parse_checked, data, 100)
    if ref is None:
        assert fast is None and fast_err == ref_err
    else:
        assert fast is not None and fast[:2] == ref[:2] and fast[2].tolist() == ref[2].tolist()


PLAIN_DATAGRAMS = st.builds(
    lambda q, ch, t, counts, sp: f"{{{q}{ch}{q},{sp}{t}{''.join(f',{sp}{c}' for c in counts)}}}".encode(),
    st.sampled_from("'\""), st.text(alphabet="AEHNZ0129 '_.-", min_size=1, max_size=34),
    st.sampled_from(["1702461372.120", "0", "-1.5", "1e9", "nan", "+3", "12345678901.1", "1.1234567890"]),
    st.lists(st.one_of(st.integers(-2 ** 31 - 2, 2 ** 31 + 2), st.sampled_from(["+5", "007", "1_000", " 3 ", "-0"])),
             min_size=0, max_size=101),
    st.sampled_from(["", " ", "\t", "  "]))


def test_fuzz_udp_fast_path_equals_the_checked_parser():
    assert fuzz_for(st.one_of(DATAGRAMS, PLAIN_DATAGRAMS), _same_as_checked) > 0
