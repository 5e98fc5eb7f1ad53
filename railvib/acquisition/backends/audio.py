"""``audio`` backend: USB audio / IEPE interfaces and USB accelerometers through PortAudio
(``sounddevice``).

The sensors file names the input ``device`` (its index, or a part of its name as PortAudio lists
it), the device rate ``sample_rate_hz`` (1 Hz … 48 kHz) and the chain's rate ``output_rate_hz``
(the device rate divided by an integer; default the integer division nearest 1 kHz). Channels are
``ch0``, ``ch1``, … (the interface's inputs). Samples are read as 24-bit-in-int32 and delivered in
volts: int32 / 2³¹ × ``volts_full_scale`` [V]; the sensors file's calibration takes volts
(``volts_per_count: 1``) with the sensor's sensitivity — an IEPE accelerometer's in V/g
(``input: accelerometer``, 100 mV/g → ``sensitivity: 0.1``; the chain integrates to velocity), a
geophone's in V/(m/s) (``input: geophone``); ``full_scale_counts`` is then in volts too.

Decimation to the chain's rate is anti-aliased by the project's one resampler
(:func:`railvib.signal.resample.resample`), applied to overlapping windows so the stream is
resampled as one record (each window reaches ``support_s`` beyond the outputs it keeps).

Time stamps: the first block's ADC time (``inputBufferAdcTime`` of the callback) is mapped once to
the host clock (epoch s), every later sample is stamped from the sample count, so stamps do not
jitter. An input overflow (PortAudio dropped samples) re-anchors the stamps at the next block's
ADC time, so the loss shows as a gap the chunker flags.

A device that disappears (the stream stops, a PortAudioError): everything received is still
delivered (the resampler's tail included), the status goes to not connected with the error
(``counters.last_error``, on /diagnostics), and the device is reopened with back-off 1, 2, 4 …
30 s; the reopened stream starts a new stamp anchor (a gap). Bounded: at most ``max_queue_s`` of
audio waits between PortAudio's thread and the driver (``dropped['queue_full']`` counts the rest).
"""
from __future__ import annotations

import collections
import math
import re
import threading
import time

import numpy as np

from railvib.acquisition.backends.base import Backend, DeviceError, RawBlock
from railvib.signal.resample import resample, support_s

MAX_RATE_HZ = 48000.0   #: highest device rate accepted [Hz]
INT32_FULL_SCALE = 2.0 ** 31
CHANNEL_RE = re.compile(r"^ch(\d{1,3})$")


def default_output_rate(fs_in: float) -> float:
    """The device rate divided by the integer that brings it nearest 1 kHz (no decimation below 2 kHz)."""
    return fs_in if fs_in <= 2000.0 else fs_in / max(1, round(fs_in / 1000.0))


def decimation_factor(fs_in: float, fs_out: float) -> int | None:
    """fs_in / fs_out when it is an integer ≥ 1 (within 1e-9), else None."""
    r = fs_in / fs_out
    k = round(r)
    return int(k) if k >= 1 and abs(r - k) <= 1e-9 * r else None


class StreamDecimator:
    """Streaming anti-aliased decimation by an integer factor R through :func:`resample`.

    Input samples are indexed from 0; output k sits at input index M + k·R (the first M input
    samples, one margin, start the filter). Every call resamples a window reaching M samples
    beyond the outputs it keeps on both sides, so the result equals the batch resampling of the
    whole stream (away from its two ends).
    """

    def __init__(self, fs_in: float, fs_out: float, n_channels: int, min_batch_s: float = 0.05):
        self.fs_in, self.fs_out = fs_in, fs_out
        self.r = decimation_factor(fs_in, fs_out)
        if self.r is None:
            raise ValueError(f"{fs_in:g} Hz / {fs_out:g} Hz is not an integer")
        self.m = 0 if self.r == 1 else self.r * (int(math.ceil(support_s(fs_in, fs_out) * fs_in / self.r)) + 1)
        self.min_batch = max(1, int(min_batch_s * fs_out)) * self.r
        self._buf = np.zeros((n_channels, 0))
        self._base = 0            # input index of _buf[:, 0]
        self.next_in = self.m     # input index of the next output sample

    def push(self, x: np.ndarray, final: bool = False):
        """(input index of the first output, outputs [n_ch, k]) or None; ``final``: also the tail,
        resampled with the record's edge (end of a stream)."""
        self._buf = np.concatenate([self._buf, np.asarray(x, dtype=np.float64)], axis=1)
        end = self._base + self._buf.shape[1]
        if self.r == 1:
            a, y = self._base, self._buf
            self._base, self._buf, self.next_in = end, self._buf[:, :0], end
            return (a, y) if y.shape[1] else None
        a = self.next_in
        b = end if final else ((end - self.m) // self.r) * self.r
        if final:
            b = a + ((end - a - 1) // self.r + 1) * self.r if end > a else a
        if b - a < (self.r if final else self.min_batch):
            return None
        w0 = max(a - self.m, self._base)
        win = self._buf[:, w0 - self._base:min(b + self.m, end) - self._base]
        if win.shape[1] < 2:
            return None
        _, y = resample(win, self.fs_in, self.fs_out)
        k0 = (a - w0) // self.r
        y = y[:, k0:k0 + (b - a) // self.r]
        self.next_in = a + y.shape[1] * self.r
        keep = max(self.next_in - self.m, self._base)
        self._buf, self._base = self._buf[:, keep - self._base:], keep
        return (a, y) if y.shape[1] else None


class AudioBackend(Backend):
    FIELDS = ("type", "device", "sample_rate_hz", "output_rate_hz", "volts_full_scale", "block_s", "max_queue_s",
              "max_backoff_s")

    def __init__(self, device=None, sample_rate_hz: float = 48000.0, output_rate_hz: float | None = None,
                 volts_full_scale: float = 1.0, block_s: float = 0.02, max_queue_s: float = 10.0,
                 max_backoff_s: float = 30.0, channels=None, sd=None, host_clock=time.time):
        super().__init__()
        self.device = device
        self.fs_in = float(sample_rate_hz)
        self.fs_out = float(output_rate_hz) if output_rate_hz else default_output_rate(self.fs_in)
        self.volts_full_scale, self.block_s = float(volts_full_scale), float(block_s)
        self.max_queue_frames = int(max_queue_s * self.fs_in)
        self.max_backoff_s = float(max_backoff_s)
        names = list(channels or ["ch0"])
        self.index = {}
        for ch in names:
            m = CHANNEL_RE.match(ch)
            if not m:
                raise DeviceError("sensors.axes.channel", f"an audio input ch0, ch1, ..., got {ch!r}")
            self.index[ch] = int(m.group(1))
        self.n_open = max(self.index.values()) + 1
        self._sd, self.host_clock = sd, host_clock
        self._lock = threading.Lock()
        self._queue = collections.deque()   # (adc time, host offset, overflow, int32 frames [n, ch])
        self._queued = 0
        self._stream = None
        self._dec = None
        self._anchor = None     # epoch time of input index 0 of the current anchor [s]
        self._n_in = 0          # input samples of the current anchor
        self._retry_at = 0.0
        self._backoff = 1.0
        self._lost = ""         # why the stream stopped (set from PortAudio's thread)

    # -- opening ------------------------------------------------------------------------------
    def _module(self):
        if self._sd is None:
            try:
                import sounddevice
            except OSError as exc:   # no PortAudio library
                raise DeviceError("backend.type", f"audio needs the PortAudio library (Debian: apt install "
                                  f"libportaudio2): {exc}") from None
            self._sd = sounddevice
        return self._sd

    def _resolve(self):
        """The PortAudio device index of ``device``; DeviceError listing the input devices."""
        sd = self._module()
        devs = list(sd.query_devices())
        inputs = [(i, d) for i, d in enumerate(devs) if d.get("max_input_channels", 0) > 0]
        listing = "; ".join(f"{i} {d['name']!r} ({d['max_input_channels']} in)" for i, d in inputs) or "none"
        if self.device is None or self.device == "":
            if not inputs:
                raise DeviceError("backend.device", f"no audio input device; input devices: {listing}")
            cand = inputs[0]
        elif isinstance(self.device, int) or str(self.device).isdigit():
            k = int(self.device)
            cand = next(((i, d) for i, d in inputs if i == k), None)
            if cand is None:
                raise DeviceError("backend.device", f"no audio input device {k}; input devices: {listing}")
        else:
            hits = [(i, d) for i, d in inputs if str(self.device).lower() in d["name"].lower()]
            if len(hits) != 1:
                raise DeviceError("backend.device", f"{'no' if not hits else 'more than one'} audio input device "
                                  f"named like {self.device!r}; input devices: {listing}")
            cand = hits[0]
        i, d = cand
        if d["max_input_channels"] < self.n_open:
            raise DeviceError("backend.device", f"audio device {i} {d['name']!r} has {d['max_input_channels']} "
                              f"inputs; the sensors file uses ch{self.n_open - 1}")
        return i, d["name"]

    def _open(self):
        sd = self._module()
        idx, name = self._resolve()
        try:
            sd.check_input_settings(device=idx, channels=self.n_open, dtype="int32", samplerate=self.fs_in)
        except Exception as exc:
            raise DeviceError("backend.sample_rate_hz", f"audio device {idx} {name!r} does not take "
                              f"{self.fs_in:g} Hz, {self.n_open} channels, 24/32-bit: {exc}") from None
        self._lost = ""
        stream = sd.InputStream(device=idx, channels=self.n_open, dtype="int32", samplerate=self.fs_in,
                                blocksize=max(1, int(round(self.block_s * self.fs_in))),
                                callback=self._callback, finished_callback=self._finished)
        stream.start()
        self._stream = stream
        self._anchor, self._n_in = None, 0
        self._dec = StreamDecimator(self.fs_in, self.fs_out, len(self.index))
        self.counters.notes.update({"device": f"{idx} {name}", "connected": True})

    def start(self):
        if not (0 < self.fs_in <= MAX_RATE_HZ):
            raise DeviceError("backend.sample_rate_hz", f"a device rate in (0, {MAX_RATE_HZ:g}] Hz, got {self.fs_in:g}")
        if not (0 < self.fs_out <= self.fs_in) or decimation_factor(self.fs_in, self.fs_out) is None:
            raise DeviceError("backend.output_rate_hz", f"the device rate {self.fs_in:g} Hz divided by an integer "
                              f"≥ 1, got {self.fs_out:g}")
        self.counters.notes.update({"reconnects": 0, "overflows": 0, "output_rate_hz": self.fs_out,
                                    "connected": False})
        try:
            self._open()
        except DeviceError:
            raise
        except Exception as exc:   # PortAudioError
            raise DeviceError("backend.device", f"cannot open audio device {self.device!r}: {exc}") from None

    # -- PortAudio's thread ---------------------------------------------------------------------
    def _callback(self, indata, frames, time_info, status):
        now = self.host_clock()
        try:
            adc, cur = float(time_info.inputBufferAdcTime), float(time_info.currentTime)
        except (AttributeError, TypeError, ValueError):
            adc, cur = 0.0, 0.0
        offset = now - cur if cur > 0 else None
        t_adc = adc + offset if (offset is not None and adc > 0) else now - frames / self.fs_in
        overflow = bool(getattr(status, "input_overflow", False))
        with self._lock:
            if self._queued + frames > self.max_queue_frames:
                self.counters.drop("queue_full", f"{self.max_queue_frames} audio frames waiting; block dropped")
                return
            self._queue.append((t_adc, overflow, np.array(indata, dtype=np.int32, copy=True)))
            self._queued += frames

    def _finished(self):
        if not self._lost:
            self._lost = "the audio stream stopped (device removed?)"

    # -- the driver's side ----------------------------------------------------------------------
    def _to_blocks(self, a_in: int, y: np.ndarray) -> list[RawBlock]:
        t0 = self._anchor + a_in / self.fs_in
        return [RawBlock(ch, t0, self.fs_out, y[j]) for j, ch in enumerate(self.index)]

    def _drain(self, final: bool = False) -> list[RawBlock]:
        with self._lock:
            items = list(self._queue)
            self._queue.clear()
            self._queued = 0
        out = []
        cols = list(self.index.values())
        for t_adc, overflow, data in items:
            if overflow:
                self.counters.notes["overflows"] += 1
            if self._anchor is None or overflow:
                if self._anchor is not None:   # re-anchor: what PortAudio dropped becomes a gap
                    out += self._flush()
                self._anchor, self._n_in = t_adc, 0
                self._dec = StreamDecimator(self.fs_in, self.fs_out, len(self.index))
            x = data[:, cols].T.astype(np.float64) * (self.volts_full_scale / INT32_FULL_SCALE)
            self._n_in += x.shape[1]
            self.counters.packets += 1
            got = self._dec.push(x)
            if got:
                out += self._to_blocks(*got)
        if final:
            out += self._flush()
        return out

    def _flush(self) -> list[RawBlock]:
        got = self._dec.push(np.zeros((len(self.index), 0)), final=True) if self._dec is not None else None
        return self._to_blocks(*got) if got else []

    def poll(self, timeout_s: float) -> list[RawBlock]:
        stream = self._stream
        if stream is not None:
            if not self._queue and timeout_s > 0:
                time.sleep(min(timeout_s, self.block_s))
            lost = self._lost
            try:
                active = bool(stream.active)
            except Exception as exc:
                active, lost = False, lost or str(exc)
            if active and not lost:
                return self._drain()
            out = self._drain(final=True)   # nothing received is lost
            self._close(f"audio device {self.counters.notes.get('device', self.device)}: "
                        f"{lost or 'the stream is no longer active'}")
            return out
        now = time.monotonic()
        if now >= self._retry_at:
            try:
                sd = self._module()
                if hasattr(sd, "_terminate"):   # PortAudio lists devices once: rescan (a re-plugged device)
                    sd._terminate()
                    sd._initialize()
                self._open()
                self.counters.notes["reconnects"] += 1
                self._backoff = 1.0
            except Exception as exc:
                self.counters.last_error = f"audio device {self.device!r}: reopen failed ({str(exc)[:160]}); retry in " \
                                           f"{self._backoff:g} s"
                self._retry_at = now + self._backoff
                self._backoff = min(2 * self._backoff, self.max_backoff_s)
        elif timeout_s > 0:
            time.sleep(min(timeout_s, self._retry_at - now))
        return []

    def _close(self, why: str):
        self.counters.last_error = why
        self.counters.notes["connected"] = False
        try:
            self._stream.close()
        except Exception:
            pass
        self._stream = None
        self._retry_at = time.monotonic() + self._backoff
        self._backoff = min(2 * self._backoff, self.max_backoff_s)

    def stop(self):
        if self._stream is not None:
            try:
                self._stream.stop()
                self._stream.close()
            except Exception:
                pass
            self._stream = None
