"""``serial`` backend: railvib's line protocol for USB ADCs (a serial port or a pseudo-terminal).

ASCII lines, NMEA-style: ``$`` + fields separated by ``,`` + ``*`` + two hex digits, the XOR of
every character between ``$`` and ``*``.

- Header, sent at start, whenever the clock or channels change, and at least once a second (so
  that a host that opens the port late learns the clock):
  ``$RVH,<sample_rate_hz>,<t0_epoch_s>,<ch0>|<ch1>|...*CS``
- Data block: ``$RVD,<first_sample_index>,<n>,<ch0 s0>,...,<ch0 s(n-1)>,<ch1 s0>,...*CS``
  counts, channel-major; sample k of the block is at t0 + (first_sample_index + k) / rate.

Lines that fail the checksum or the field count are counted as malformed and dropped; data
before the first header is dropped (counted). Baud rate and port come from the sensors file.

Everything a line says is bounded before it is believed: the line length (:func:`max_line_chars`),
the number of samples per channel (``max_samples``, default 1 s at the header's rate), the number
of channels (:data:`MAX_CHANNELS`), every number's length (:data:`MAX_NUMBER_CHARS`), counts
within int32, the rate (0 < rate <= :data:`MAX_RATE_HZ`), the time finite and the sample index
within 2^53. A block whose time is implausible is counted per reason and dropped without moving
the stream (:class:`base.TimeGuard`).
"""
from __future__ import annotations

import os
import select
import termios
import tty

import numpy as np

from railvib.acquisition.backends.base import GUARD_FIELDS, Backend, DeviceError, RawBlock, TimeGuard

MAX_NUMBER_CHARS = 24
MAX_CHANNELS = 64
MAX_RATE_HZ = 1e6
MAX_COUNT = 2 ** 31 - 1
#: smallest count (int32)
MIN_COUNT = -2 ** 31
MAX_INDEX = 2 ** 53


class LineError(ValueError):
    """A line that is not a valid record of the serial line protocol."""


def max_line_chars(max_samples: int, n_channels: int = MAX_CHANNELS) -> int:
    """The longest line that can hold ``max_samples`` per channel of ``n_channels``."""
    return 64 + (max_samples * n_channels + 2) * (MAX_NUMBER_CHARS + 1) + n_channels * 33


def checksum(body: str) -> str:
    c = 0
    for ch in body:
        c ^= ord(ch)
    return f"{c:02X}"


def frame(body: str) -> str:
    """A complete line for ``body`` (the part between ``$`` and ``*``)."""
    return f"${body}*{checksum(body)}\n"


def header_line(fs_hz: float, t0_s: float, channels) -> str:
    return frame(f"RVH,{fs_hz:.9g},{t0_s:.6f},{'|'.join(channels)}")


def data_line(first_index: int, counts: np.ndarray) -> str:
    """``counts`` [n_channels, n]."""
    n = counts.shape[1]
    return frame(f"RVD,{first_index},{n}," + ",".join(str(int(x)) for x in counts.reshape(-1)))


def _number(text: str, kind=float):
    if len(text) > MAX_NUMBER_CHARS:
        raise LineError(f"a number of {len(text)} characters; at most {MAX_NUMBER_CHARS}")
    try:
        return kind(text)
    except ValueError:
        raise LineError(f"{text[:30]!r} is not {'an integer' if kind is int else 'a number'}") from None


def parse_line(line: str, max_samples: int = 100_000):
    """('H', (fs, t0, channels)) or ('D', (first_index, counts[n_ch, n])); LineError if malformed.

    ``max_samples``: most samples per channel a data line may carry.
    """
    line = line.strip()
    if len(line) > max_line_chars(max_samples):
        raise LineError(f"line of {len(line)} characters; at most {max_line_chars(max_samples)}")
    if not line.startswith("$") or "*" not in line:
        raise LineError("no $...* frame")
    body, cs = line[1:].rsplit("*", 1)
    if checksum(body) != cs.upper():
        raise LineError("checksum mismatch")
    f = body.split(",")
    if f[0] == "RVH" and len(f) == 4:
        fs, t0 = _number(f[1]), _number(f[2])
        if not (0 < fs <= MAX_RATE_HZ):
            raise LineError(f"sample rate {fs!r}: expected 0 < rate <= {MAX_RATE_HZ:g} Hz")
        if not np.isfinite(t0):
            raise LineError("time is not finite")
        names = f[3].split("|")
        if len(names) > MAX_CHANNELS or any(not (0 < len(n) <= 32) or not n.isprintable() for n in names):
            raise LineError(f"channels: expected 1-{MAX_CHANNELS} names of 1-32 characters")
        if len(set(names)) != len(names):
            raise LineError("duplicate channel names")
        return "H", (fs, t0, names)
    if f[0] == "RVD" and len(f) >= 4:
        first, n = _number(f[1], int), _number(f[2], int)
        if not (0 <= first < MAX_INDEX):
            raise LineError(f"first sample index {first}: expected 0 <= index < 2^53")
        if not (0 < n <= max_samples):
            raise LineError(f"n = {n}: expected 1..{max_samples} samples per channel")
        if (len(f) - 3) % n or (len(f) - 3) // n > MAX_CHANNELS:
            raise LineError(f"{len(f) - 3} values is not a multiple of n = {n} (at most {MAX_CHANNELS} channels)")
        vals = np.array([_number(x, int) for x in f[3:]], dtype=np.float64)
        if np.any((vals > MAX_COUNT) | (vals < MIN_COUNT)):
            raise LineError("a count beyond int32 (-2^31 .. 2^31 - 1)")
        return "D", (first, vals.reshape(-1, n))
    raise LineError(f"unknown record {f[0][:10]!r} or wrong field count")


_BAUD = {9600: termios.B9600, 115200: termios.B115200, 230400: termios.B230400,
         460800: termios.B460800, 921600: termios.B921600}


class SerialBackend(Backend):
    FIELDS = ("type", "port", "baud", "max_samples") + GUARD_FIELDS

    def __init__(self, port: str, baud: int = 921600, max_samples: int | None = None, max_future_s: float = 60.0,
                 max_past_s: float = 0.0, host_clock=None):
        super().__init__()
        if baud not in _BAUD:
            raise ValueError(f"baud {baud}: expected one of {sorted(_BAUD)}")
        self.port, self.baud = port, baud
        self.max_samples = int(max_samples) if max_samples else None  # None: 1 s at the header's rate
        kw = {"host_clock": host_clock} if host_clock else {}
        self.guard = TimeGuard(self.counters, max_future_s, max_past_s, **kw)
        self.fd = None
        self._buf = b""
        self._header = None
        self._discarding = False   # dropping the rest of an overlong line, up to its newline

    def _limit(self) -> int:
        """Most samples per channel a data line may carry now."""
        if self.max_samples:
            return self.max_samples
        return max(1, int(round(self._header[0]))) if self._header else 1000

    def start(self):
        try:
            self.fd = os.open(self.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise DeviceError("backend.port", f"cannot open serial device {self.port}: {exc.strerror or exc}") from None
        if os.isatty(self.fd):
            try:
                tty.setraw(self.fd, termios.TCSANOW)  # TCSANOW: keep what the device already sent
                attrs = termios.tcgetattr(self.fd)
                attrs[4] = attrs[5] = _BAUD[self.baud]
                termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
            except termios.error as exc:
                os.close(self.fd)
                self.fd = None
                raise DeviceError("backend.port", f"cannot set up serial device {self.port}: {exc}") from None

    def poll(self, timeout_s: float) -> list[RawBlock]:
        ready, _, _ = select.select([self.fd], [], [], max(0.0, timeout_s))
        if ready:
            try:
                while True:
                    chunk = os.read(self.fd, 1 << 16)
                    if not chunk:
                        break
                    self._buf += chunk
                    if len(self._buf) > 1 << 22:
                        break  # bounded per poll; the rest waits in the kernel
            except (BlockingIOError, OSError):
                pass
        out = []
        if self._discarding:
            end = self._buf.find(b"\n")
            self._buf, self._discarding = (b"", True) if end < 0 else (self._buf[end + 1:], False)
        *lines, self._buf = self._buf.split(b"\n")
        for raw in lines:
            if not raw.strip():
                continue
            self.counters.packets += 1
            try:
                kind, payload = parse_line(raw.decode("ascii", errors="strict"), self._limit())
            except (LineError, UnicodeDecodeError) as exc:
                self.counters.malformed += 1
                self.counters.last_error = f"malformed line: {str(exc)[:200]}"
                continue
            if kind == "H":
                self._header = payload
                continue
            if self._header is None:
                self.counters.notes["before_header"] = self.counters.notes.get("before_header", 0) + 1
                continue
            fs, t0, names = self._header
            first, counts = payload
            if counts.shape[0] != len(names):
                self.counters.malformed += 1
                self.counters.last_error = f"data line with {counts.shape[0]} channels, header has {len(names)}"
                continue
            for name, row in zip(names, counts):
                out += self.guard.check(RawBlock(name, t0 + first / fs, fs, row))
        limit = max_line_chars(self._limit(), len(self._header[2]) if self._header else MAX_CHANNELS)
        if len(self._buf) > limit:  # a line that never ends: drop it
            self.counters.malformed += 1
            self.counters.last_error = f"malformed line: longer than {limit} characters without an end"
            self._buf, self._discarding = b"", True
        return out

    def stop(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
