"""The audio backend (issue 12, item 1): USB audio / IEPE interfaces through PortAudio.

With a fake ``sounddevice`` (dependency injection): the stamps from the first ADC time and the
sample count, anti-aliased decimation equal to the batch resampler, an overflow as a gap, a device
that disappears (everything received delivered, status, reopened). Through JACK's dummy driver
(Debian jackd2): a sine played by a PortAudio output stream into the backend's input stream comes
out with the right amplitude, rate and stamps. Bad configuration: one line naming the field."""
import math
import os
import shutil
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from railvib.acquisition.backends.audio import AudioBackend, StreamDecimator
from railvib.acquisition.backends.base import DeviceError
from railvib.acquisition.chunker import FLAG_GAP
from railvib.acquisition.config import load_device_config
from railvib.acquisition.driver import Acquisition
from railvib.config import ConfigError
from railvib.signal.resample import resample
from tests.conftest import ROOT

FS_IN, FS_OUT = 48000.0, 1000.0
EPOCH = 1.7e9          # the fake host clock: EPOCH + the stream clock [s]


class FakeStream:
    """Calls the callback from a thread with frames of ``source(k)`` (k: frame index) and an ADC time
    of adc0 + k / fs; ``fail()`` makes it stop like an unplugged device."""

    def __init__(self, sd, device, channels, dtype, samplerate, blocksize, callback, finished_callback):
        assert dtype == "int32"
        self.sd, self.channels, self.fs, self.block = sd, channels, samplerate, blocksize
        self.callback, self.finished = callback, finished_callback
        self.active = False
        self._k = 0
        sd.streams.append(self)

    def start(self):
        self.active = True

    def run_blocks(self, n_blocks, overflow_at=None, jitter_s=0.0):
        rng = np.random.default_rng(1)
        for b in range(n_blocks):
            k = np.arange(self._k, self._k + self.block)
            data = np.stack([self.sd.source(k, c) for c in range(self.channels)], axis=1).astype(np.int32)
            adc = self.sd.adc0 + self._k / self.fs
            j = jitter_s * rng.random() if b else 0.0   # the ADC and host clocks jitter after the first block
            ti = SimpleNamespace(inputBufferAdcTime=adc + j, currentTime=adc + 0.004 + j)
            status = SimpleNamespace(input_overflow=(b == overflow_at))
            if b == overflow_at:   # PortAudio dropped 480 frames before this block
                self._k += 480
                k = k + 480
                data = np.stack([self.sd.source(k, c) for c in range(self.channels)], axis=1).astype(np.int32)
                ti = SimpleNamespace(inputBufferAdcTime=self.sd.adc0 + self._k / self.fs,
                                     currentTime=self.sd.adc0 + self._k / self.fs + 0.004)
            self.sd.now = ti.currentTime
            self.callback(data, self.block, ti, status)
            self._k += self.block

    def fail(self):
        self.active = False
        self.finished()

    def stop(self):
        self.active = False

    def close(self):
        self.active = False


class FakeSD:
    """The part of ``sounddevice`` the backend uses."""

    def __init__(self, devices, source, adc0=12.5):
        self.devices, self.source, self.adc0, self.now = devices, source, adc0, adc0
        self.streams = []

    def query_devices(self):
        return self.devices

    def check_input_settings(self, device, channels, dtype, samplerate):
        if samplerate > 48000:
            raise ValueError("Invalid sample rate")

    def InputStream(self, **kw):
        return FakeStream(self, **kw)

    def clock(self):
        return EPOCH + self.now


def _sine_source(amp_fs, f_hz):
    return lambda k, c: np.round(amp_fs * (c + 1) * 2 ** 31 * np.sin(2 * math.pi * f_hz * k / FS_IN))


def _backend(sd, **kw):
    args = dict(device="Focusrite", sample_rate_hz=FS_IN, output_rate_hz=FS_OUT, volts_full_scale=2.0,
                block_s=1024 / FS_IN, channels=["ch0", "ch1"], sd=sd, host_clock=sd.clock)
    args.update(kw)
    return AudioBackend(**args)


DEVICES = [{"name": "HDMI out", "max_input_channels": 0}, {"name": "Focusrite Scarlett 2i2", "max_input_channels": 2}]


def test_stamps_come_from_the_first_adc_time_and_the_sample_count():
    sd = FakeSD(DEVICES, _sine_source(0.25, 50.0))
    be = _backend(sd)
    be.start()
    sd.streams[0].run_blocks(60, jitter_s=0.003)   # the host clock jitters by 3 ms: the stamps must not
    blocks = be.poll(0.0)
    m = be._dec.m
    anchor = EPOCH + sd.adc0   # ADC time mapped once to the host clock
    ch0 = [b for b in blocks if b.channel == "ch0"]
    assert ch0[0].t0_s == pytest.approx(anchor + m / FS_IN, abs=1e-6)
    n = 0
    for b in ch0:
        assert b.fs_hz == FS_OUT
        assert b.t0_s == pytest.approx(ch0[0].t0_s + n / FS_OUT, abs=1e-6)   # 3 ms jitter would show
        n += b.values.size
    # volts: 0.25 of full scale × 2 V; ch1 twice that; a 50 Hz sine passes the decimation unchanged
    v0 = np.concatenate([b.values for b in ch0])
    v1 = np.concatenate([b.values for b in blocks if b.channel == "ch1"])
    t = (m + np.arange(v0.size) * 48) / FS_IN
    np.testing.assert_allclose(v0, 0.5 * np.sin(2 * math.pi * 50.0 * t), atol=1e-4)
    np.testing.assert_allclose(v1, 2 * v0, atol=2e-4)


def test_decimation_rejects_what_would_alias():
    """A 700 Hz tone at 48 kHz is above the new Nyquist (500 Hz): it must not come out at 300 Hz."""
    sd = FakeSD(DEVICES, _sine_source(0.25, 700.0))
    be = _backend(sd)
    be.start()
    sd.streams[0].run_blocks(60)
    v = np.concatenate([b.values for b in be.poll(0.0) if b.channel == "ch0"])
    assert np.max(np.abs(v)) < 0.5 * 10 ** (-100 / 20)   # ≥ 100 dB down


@settings(max_examples=25, deadline=None)
@given(sizes=st.lists(st.integers(1, 3000), min_size=5, max_size=40))
def test_streaming_decimation_equals_the_batch_resampler(sizes):
    rng = np.random.default_rng(len(sizes))
    x = rng.standard_normal((1, sum(sizes)))
    dec = StreamDecimator(FS_IN, FS_OUT, 1)
    got, pos = [], 0
    for n in sizes:
        r = dec.push(x[:, pos:pos + n])
        pos += n
        if r:
            assert r[0] == dec.m + 48 * sum(g.shape[1] for g in got)   # outputs continue each other
            got.append(r[1])
    if not got:
        return
    y = np.concatenate(got, axis=1)
    _, ref = resample(x, FS_IN, FS_OUT)
    k0 = dec.m // 48
    np.testing.assert_allclose(y, ref[:, k0:k0 + y.shape[1]], atol=1e-9)


def test_an_input_overflow_becomes_a_flagged_gap(tmp_path):
    sd = FakeSD(DEVICES, _sine_source(0.1, 50.0))
    cfg = load_device_config(_yaml(tmp_path))
    acq = Acquisition(cfg, backend=_backend(sd, channels=["ch0"]))
    acq.start()
    sd.streams[0].run_blocks(40, overflow_at=20)
    chunks = acq.step(0.0) + acq.step(0.0)
    gap = [c for c in chunks if c.flags & FLAG_GAP]
    assert len(gap) == 1 and gap[0].gap_samples > 0
    assert acq.backend.counters.notes["overflows"] == 1


def test_a_device_that_disappears_loses_nothing_and_is_reopened():
    sd = FakeSD(DEVICES, _sine_source(0.1, 50.0))
    be = _backend(sd, channels=["ch0"])
    be.start()
    s0 = sd.streams[0]
    s0.run_blocks(30)
    s0.fail()
    blocks = be.poll(0.0)
    n_in = 30 * 1024
    n_out = sum(b.values.size for b in blocks)
    # every input sample after the first margin is in an output (the tail with the record's edge)
    assert n_out == math.ceil((n_in - be._dec.m) / 48)
    c = be.counters
    assert c.notes["connected"] is False and "stream stopped" in c.last_error and "Focusrite" in c.last_error
    be._retry_at = 0.0   # do not wait for the back-off here
    be.poll(0.0)
    assert c.notes["connected"] is True and c.notes["reconnects"] == 1 and len(sd.streams) == 2


def test_a_device_that_does_not_exist_is_a_device_error_listing_the_inputs():
    sd = FakeSD(DEVICES, _sine_source(0.1, 50.0))
    with pytest.raises(DeviceError) as e:
        _backend(sd, device="Behringer").start()
    assert "field 'backend.device'" in str(e.value)
    assert "no audio input device named like 'Behringer'; input devices: 1 'Focusrite Scarlett 2i2' (2 in)" in str(e.value)
    with pytest.raises(DeviceError, match=r"backend.device.*has 2 inputs; the sensors file uses ch3"):
        _backend(sd, channels=["ch3"]).start()


def _yaml(tmp_path, backend="{type: audio, device: Focusrite, sample_rate_hz: 48000, output_rate_hz: 1000}",
          channel="ch0"):
    p = tmp_path / "audio.yaml"
    p.write_text(f"""device: iepe_box
chunk_s: 0.05
backend: {backend}
sensors:
  - id: acc
    kind: accelerometer
    axes: [{{axis: z, channel: {channel}, calibration: {{input: accelerometer, volts_per_count: 1.0, sensitivity: 0.1}}}}]
""")
    return p


@pytest.mark.parametrize("backend,field,expected", [
    ("{type: audio, sample_rate_hz: 96000}", "backend.sample_rate_hz", "a device rate of at most 48000 Hz, got 96000"),
    ("{type: audio, sample_rate_hz: 48000, output_rate_hz: 96000}", "backend.output_rate_hz",
     "at most the device rate sample_rate_hz 48000 Hz, got 96000"),
    ("{type: audio, sample_rate_hz: 44100, output_rate_hz: 1000}", "backend.output_rate_hz",
     "sample_rate_hz 44100 divided by an integer (e.g. 1002.27 or 980), got 1000"),
    ("{type: audio, device: -1}", "backend.device", "a device index >= 0"),
])
def test_bad_rates_and_devices_name_the_field(tmp_path, backend, field, expected):
    with pytest.raises(ConfigError) as e:
        load_device_config(_yaml(tmp_path, backend))
    assert f"field '{field}'" in str(e.value) and expected in str(e.value), str(e.value)


def test_a_channel_that_is_not_an_input_names_the_field(tmp_path):
    with pytest.raises(ConfigError, match=r"sensors\[0\]\.axes\[0\]\.channel.*an audio input ch0, ch1"):
        load_device_config(_yaml(tmp_path, channel="left"))


def test_sensor_driver_with_a_missing_device_exits_2_with_one_line(ros_env, tmp_path):
    try:
        import sounddevice  # noqa: F401
    except OSError as exc:   # no PortAudio library
        pytest.skip(f"PortAudio not installed (Debian libportaudio2): {exc}")
    sens = _yaml(tmp_path, "{type: audio, device: no-such-interface, sample_rate_hz: 48000}")
    env = dict(ros_env, JACK_NO_START_SERVER="1")
    r = subprocess.run([sys.executable, "-m", "nodes.sensor_driver", "--ros-args", "-p", f"sensors_file:={sens}"],
                       env=env, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip() and not x.startswith(("Cannot connect", "jack", "JACK"))]
    assert len(lines) == 1 and str(sens) in lines[0] and "field 'backend.device'" in lines[0], r.stderr
    assert "no audio input device named like 'no-such-interface'" in lines[0]


# --- through JACK's dummy driver -----------------------------------------------------------------

def _last_run(chunks) -> int:
    """Samples since the last gap."""
    n = 0
    for c in chunks:
        n = c.samples.shape[1] if c.flags & FLAG_GAP else n + c.samples.shape[1]
    return n


@pytest.fixture
def jack_server(tmp_path):
    if shutil.which("jackd") is None or shutil.which("jack_connect") is None:
        pytest.skip("jackd2 not installed (Debian: apt install jackd2; .ci/run installs it)")
    name = f"railvib{os.getpid()}"
    env = dict(os.environ, JACK_NO_AUDIO_RESERVATION="1", JACK_DEFAULT_SERVER=name)
    log = open(tmp_path / "jackd.log", "w")
    proc = subprocess.Popen(["jackd", "-n", name, "-d", "dummy", "-r", "48000", "-p", "1024"],
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            pytest.skip(f"jackd exited: {(tmp_path / 'jackd.log').read_text()[-300:]}")
        if subprocess.run(["jack_lsp", "-s", name], env=env, capture_output=True).returncode == 0:
            break
        time.sleep(0.1)
    old = {k: os.environ.get(k) for k in ("JACK_DEFAULT_SERVER", "JACK_NO_AUDIO_RESERVATION")}
    os.environ.update(JACK_DEFAULT_SERVER=name, JACK_NO_AUDIO_RESERVATION="1")
    yield env
    sd = sys.modules.get("sounddevice")
    if sd is not None:   # PortAudio leaves the JACK server before it goes (else it aborts at exit)
        sd._terminate()
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    proc.terminate()
    proc.wait(10)
    log.close()
    if sd is not None:
        sd._initialize()


def test_a_sine_through_jack_arrives_with_amplitude_rate_and_stamps(jack_server, tmp_path):
    sd = pytest.importorskip("sounddevice")
    sd._terminate()   # PortAudio lists host APIs at initialisation: now JACK is up
    sd._initialize()
    if not any("JACK" in h["name"] for h in sd.query_hostapis()):
        pytest.skip("PortAudio has no JACK host API here")
    amp, f_hz = 0.5, 100.0
    phase = [0]

    def play(out, frames, time_info, status):
        k = phase[0] + np.arange(frames)
        phase[0] += frames
        out[:, 0] = amp * np.sin(2 * math.pi * f_hz * k / FS_IN)
    out = sd.OutputStream(samplerate=FS_IN, channels=1, dtype="float32", callback=play)
    out.start()
    sens = _yaml(tmp_path, "{type: audio, device: system, sample_rate_hz: 48000, output_rate_hz: 1000, "
                           "volts_full_scale: 2.0}")
    sens.write_text(sens.read_text().replace("input: accelerometer, volts_per_count: 1.0, sensitivity: 0.1",
                                             "input: geophone, volts_per_count: 1.0, sensitivity: 28.8"))
    acq = Acquisition(load_device_config(sens))
    acq.start()
    try:
        ports = subprocess.run(["jack_lsp"], env=jack_server, capture_output=True, text=True).stdout.split()
        src = [p for p in ports if p.startswith("PortAudio") and "out" in p]
        dst = [p for p in ports if p.startswith("PortAudio") and "in" in p]
        assert src and dst, ports
        subprocess.run(["jack_disconnect", "system:capture_1", dst[0]], env=jack_server, capture_output=True)
        subprocess.run(["jack_connect", src[0], dst[0]], env=jack_server, check=True, capture_output=True)
        t_host = time.time()
        chunks = []
        t_end = time.monotonic() + 20
        while time.monotonic() < t_end and _last_run(chunks) < 3000:
            chunks += acq.step(0.02)
    finally:
        acq.stop()
        out.stop()
        out.close()
    assert _last_run(chunks) >= 3000, [(c.flags, c.gap_samples) for c in chunks if c.flags]
    assert all(c.fs_hz == FS_OUT for c in chunks)
    for a, b in zip(chunks, chunks[1:]):     # monotonic; contiguous unless PortAudio reported an overflow
        end = a.t0_s + a.samples.shape[1] / FS_OUT
        assert b.t0_s == pytest.approx(end, abs=1e-6) or (b.flags & FLAG_GAP and b.t0_s > end)
    assert sum(bool(c.flags & FLAG_GAP) for c in chunks) <= acq.backend.counters.notes["overflows"]
    assert abs(chunks[0].t0_s - t_host) < 2.0          # mapped to the host clock
    steady = np.concatenate([c.samples[0] for c in chunks])[-2000:]   # 200 periods, after the ports were joined
    want = amp * 2.0 / 28.8                   # full-scale fraction × V full scale / V/(m/s)
    assert math.sqrt(2) * np.sqrt(np.mean(steady ** 2)) == pytest.approx(want, rel=0.01)
    crossings = np.count_nonzero(np.diff(np.signbit(steady)))
    assert crossings / 2 / (steady.size / FS_OUT) == pytest.approx(f_hz, rel=0.02)
