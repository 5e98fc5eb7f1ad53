"""``udp`` backend: the Raspberry Shake UDP data-cast.

A Shake sends one datagram per channel and block, ASCII:

    {'EHZ', 1702461372.120, 312, 290, -15, ...}

the channel code in quotes, the epoch time of the first sample [s], then the samples in counts.
The sample rate is not in the datagram; it comes from the sensors file (a Shake: 100 Hz).

Everything a datagram says is bounded before it is believed: its size, the number of samples
(``max_samples``, default 1 s at the sample rate; a Shake sends 25-50), the length of every
number (:data:`MAX_NUMBER_CHARS`), counts within int32, the time finite. A datagram that does
not parse is counted as malformed and dropped; a channel not in the sensors file is counted as
unknown; a datagram whose time is implausible (far future, far past, a repeat, a lone jump) is
counted per reason and dropped without moving the stream (:class:`base.TimeGuard`).

The socket is bound exclusively (no SO_REUSEADDR: a second driver on the port fails at start)
and asks the kernel for its drop count (``SO_RXQ_OVFL``): datagrams lost because the receive
buffer was full are counted in ``counters.os_dropped``.
"""
from __future__ import annotations

import errno
import re
import select
import socket
import struct

import numpy as np

from railvib.acquisition.backends.base import GUARD_FIELDS, Backend, DeviceError, RawBlock, TimeGuard

#: longest number a datagram may carry (characters): an int32 count has at most 11, an epoch
#: time with microseconds 17
MAX_NUMBER_CHARS = 24
#: largest count (a 32-bit ADC: int32)
MAX_COUNT = 2 ** 31 - 1
#: smallest count (int32)
MIN_COUNT = -2 ** 31
#: Linux SO_RXQ_OVFL (socket option 40): recvmsg carries the kernel's cumulative drop count
SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40)


class DatagramError(ValueError):
    """A datagram that is not a valid Shake data-cast block."""


def max_datagram_bytes(max_samples: int) -> int:
    """The largest datagram that can hold ``max_samples`` numbers of bounded length."""
    return 64 + (max_samples + 1) * (MAX_NUMBER_CHARS + 2)


#: a well-formed datagram as a Shake sends it: a quoted channel, a decimal time, then plain
#: integers of at most 18 digits; only these take the fast path of :func:`parse_datagram`
_PLAIN = re.compile(rb"\{\s*(['\"])([ -+\--~]{1,32})\1\s*,\s*([+-]?\d{1,10}(?:\.\d{1,9})?)\s*,"
                    rb"((?:\s*[+-]?\d{1,18}\s*,)*\s*[+-]?\d{1,18}\s*)\}")


def parse_datagram(data: bytes, max_samples: int = 1000) -> tuple[str, float, np.ndarray]:
    """(channel, t0 [s], counts) of one datagram; DatagramError saying what is wrong.

    A datagram of the plain form (:data:`_PLAIN`) is parsed in one pass in C; every other goes
    through the field-by-field checks, which give the same result for the plain form (tested)."""
    if len(data) > max_datagram_bytes(max_samples):
        raise DatagramError(f"{len(data)} bytes; at most {max_datagram_bytes(max_samples)} for {max_samples} samples")
    m = _PLAIN.fullmatch(data.strip())
    if m is not None:
        counts = np.array(list(map(int, m[4].split(b","))), dtype=np.float64)  # exact below 2^53
        if counts.size <= max_samples and not np.any((counts > MAX_COUNT) | (counts < MIN_COUNT)):
            return m[2].decode("ascii"), float(m[3]), counts
    return _parse_checked(data, max_samples)


def _parse_checked(data: bytes, max_samples: int) -> tuple[str, float, np.ndarray]:
    """parse_datagram's path for every datagram: each field checked, the error named."""
    try:
        text = data.decode("ascii").strip()
    except UnicodeDecodeError:
        raise DatagramError("not ASCII") from None
    if not (text.startswith("{") and text.endswith("}")):
        raise DatagramError("not enclosed in { }")
    parts = [p.strip() for p in text[1:-1].split(",")]
    if len(parts) < 3:
        raise DatagramError("fewer than three fields")
    if len(parts) - 2 > max_samples:
        raise DatagramError(f"{len(parts) - 2} samples; at most {max_samples}")
    ch = parts[0]
    if len(ch) < 3 or len(ch) > 34 or ch[0] not in "'\"" or ch[-1] != ch[0] or not ch[1:-1].isprintable():
        raise DatagramError(f"channel {ch[:40]!r} not a quoted name of 1-32 characters")
    long = next((p for p in parts[1:] if len(p) > MAX_NUMBER_CHARS), None)
    if long is not None:
        raise DatagramError(f"a number of {len(long)} characters; at most {MAX_NUMBER_CHARS}")
    try:
        t0 = float(parts[1])
        ints = [int(p) for p in parts[2:]]
    except ValueError as exc:
        raise DatagramError(f"bad number: {str(exc)[:80]}") from None
    if not np.isfinite(t0):
        raise DatagramError("time is not finite")
    counts = np.array(ints, dtype=np.float64)
    if np.any((counts > MAX_COUNT) | (counts < MIN_COUNT)):
        raise DatagramError("a count beyond int32 (-2^31 .. 2^31 - 1)")
    return ch[1:-1], t0, counts


class ShakeUdpBackend(Backend):
    FIELDS = ("type", "host", "port", "sample_rate_hz", "max_samples") + GUARD_FIELDS
    MAX_PER_POLL = 5000   # datagrams read per poll at most

    def __init__(self, port: int, sample_rate_hz: float = 100.0, host: str = "0.0.0.0", channels=None,
                 max_samples: int | None = None, max_future_s: float = 60.0, max_past_s: float = 0.0,
                 host_clock=None):
        super().__init__()
        self.host, self.port, self.fs_hz = host, int(port), float(sample_rate_hz)
        self.max_samples = int(max_samples) if max_samples else max(1, int(round(self.fs_hz)))
        self.known = set(channels or [])
        kw = {"host_clock": host_clock} if host_clock else {}
        self.guard = TimeGuard(self.counters, max_future_s, max_past_s, sender_clock=True, **kw)
        self.sock = None
        self._bufsize = max_datagram_bytes(self.max_samples) + 1  # one more: a longer datagram shows as too long

    def start(self):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
            try:
                sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
                self._ovfl = True
            except OSError:
                self._ovfl = False  # not Linux: no drop count
            sock.bind((self.host, self.port))
        except OSError as exc:
            sock.close()
            if exc.errno == errno.EADDRINUSE:
                raise DeviceError("backend.port", f"UDP port {self.port} on {self.host} is already in use "
                                  "(another sensor_driver?)") from None
            raise DeviceError("backend.port", f"cannot bind UDP port {self.port} on {self.host}: "
                              f"{exc.strerror or exc}") from None
        sock.setblocking(False)
        self.sock = sock
        self.port = sock.getsockname()[1]
        self.counters.notes["max_samples"] = self.max_samples

    def _recv(self):
        """(datagram, truncated) or None when nothing is waiting; updates the kernel drop count."""
        try:
            data, anc, flags, _ = self.sock.recvmsg(self._bufsize, socket.CMSG_SPACE(4))
        except (BlockingIOError, InterruptedError):
            return None
        for level, kind, payload in anc:
            if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(payload) >= 4:
                self.counters.os_dropped = struct.unpack("=I", payload[:4])[0]
        return data, bool(flags & socket.MSG_TRUNC)

    def poll(self, timeout_s: float) -> list[RawBlock]:
        out = []
        ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout_s))
        if not ready:
            return out
        for _ in range(self.MAX_PER_POLL):   # a flood must not keep the driver from publishing
            got = self._recv()
            if got is None:
                break
            data, truncated = got
            self.counters.packets += 1
            try:
                if truncated:
                    raise DatagramError(f"longer than {self._bufsize - 1} bytes (at most {self.max_samples} samples)")
                ch, t0, counts = parse_datagram(data, self.max_samples)
            except DatagramError as exc:
                self.counters.malformed += 1
                self.counters.last_error = f"malformed datagram: {exc}"
                continue
            if self.known and ch not in self.known:
                self.counters.unknown_channel += 1
                self.counters.last_error = f"unknown channel {ch!r}"
                continue
            out += self.guard.check(RawBlock(ch, t0, self.fs_hz, counts))
        return out

    def stop(self):
        if self.sock:
            self.sock.close()
            self.sock = None
