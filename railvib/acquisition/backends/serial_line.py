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
"""
from __future__ import annotations

import os
import select
import termios
import tty

import numpy as np

from railvib.acquisition.backends.base import Backend, RawBlock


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


def parse_line(line: str):
    """('H', (fs, t0, channels)) or ('D', (first_index, counts[n_ch?])); ValueError if malformed."""
    line = line.strip()
    if not line.startswith("$") or "*" not in line:
        raise ValueError("no $...* frame")
    body, cs = line[1:].rsplit("*", 1)
    if checksum(body) != cs.upper():
        raise ValueError("checksum mismatch")
    f = body.split(",")
    if f[0] == "RVH" and len(f) == 4:
        fs, t0 = float(f[1]), float(f[2])
        if not (fs > 0):
            raise ValueError("sample rate must be > 0")
        return "H", (fs, t0, f[3].split("|"))
    if f[0] == "RVD" and len(f) >= 4:
        first, n = int(f[1]), int(f[2])
        vals = np.array([int(x) for x in f[3:]], dtype=np.float64)
        if n <= 0 or vals.size % n:
            raise ValueError(f"{vals.size} values is not a multiple of n = {n}")
        return "D", (first, vals.reshape(-1, n))
    raise ValueError(f"unknown record {f[0]!r} or wrong field count")


_BAUD = {9600: termios.B9600, 115200: termios.B115200, 230400: termios.B230400,
         460800: termios.B460800, 921600: termios.B921600}


class SerialBackend(Backend):
    FIELDS = ("type", "port", "baud")

    def __init__(self, port: str, baud: int = 921600):
        super().__init__()
        if baud not in _BAUD:
            raise ValueError(f"baud {baud}: expected one of {sorted(_BAUD)}")
        self.port, self.baud = port, baud
        self.fd = None
        self._buf = b""
        self._header = None

    def start(self):
        self.fd = os.open(self.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        if os.isatty(self.fd):
            tty.setraw(self.fd, termios.TCSANOW)  # TCSANOW: keep what the device already sent
            attrs = termios.tcgetattr(self.fd)
            attrs[4] = attrs[5] = _BAUD[self.baud]
            termios.tcsetattr(self.fd, termios.TCSANOW, attrs)

    def poll(self, timeout_s: float) -> list[RawBlock]:
        ready, _, _ = select.select([self.fd], [], [], max(0.0, timeout_s))
        if ready:
            try:
                while True:
                    chunk = os.read(self.fd, 1 << 16)
                    if not chunk:
                        break
                    self._buf += chunk
            except (BlockingIOError, OSError):
                pass
        out = []
        *lines, self._buf = self._buf.split(b"\n")
        for raw in lines:
            if not raw.strip():
                continue
            self.counters.packets += 1
            try:
                kind, payload = parse_line(raw.decode("ascii", errors="strict"))
            except (ValueError, UnicodeDecodeError) as exc:
                self.counters.malformed += 1
                self.counters.last_error = f"malformed line: {exc}"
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
                out.append(RawBlock(name, t0 + first / fs, fs, row))
        if len(self._buf) > 1 << 20:  # a line that never ends: drop it
            self.counters.malformed += 1
            self._buf = b""
        return out

    def stop(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
