"""``udp`` backend: the Raspberry Shake UDP data-cast.

A Shake sends one datagram per channel and block, ASCII:

    {'EHZ', 1702461372.120, 312, 290, -15, ...}

the channel code in quotes, the epoch time of the first sample [s], then the samples in counts.
The sample rate is not in the datagram; it comes from the sensors file (a Shake: 100 Hz).
A datagram that does not parse is counted as malformed and dropped; a channel not in the
sensors file is counted as unknown.
"""
from __future__ import annotations

import select
import socket

import numpy as np

from railvib.acquisition.backends.base import Backend, RawBlock


def parse_datagram(data: bytes) -> tuple[str, float, np.ndarray]:
    """(channel, t0 [s], counts) of one datagram; ValueError if it is malformed."""
    try:
        text = data.decode("ascii").strip()
    except UnicodeDecodeError:
        raise ValueError("not ASCII") from None
    if not (text.startswith("{") and text.endswith("}")):
        raise ValueError("not enclosed in { }")
    parts = [p.strip() for p in text[1:-1].split(",")]
    if len(parts) < 3:
        raise ValueError("fewer than three fields")
    ch = parts[0]
    if len(ch) < 3 or ch[0] not in "'\"" or ch[-1] != ch[0]:
        raise ValueError(f"channel {ch!r} not quoted")
    try:
        t0 = float(parts[1])
        counts = np.array([int(p) for p in parts[2:]], dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"bad number: {exc}") from None
    if not np.isfinite(t0):
        raise ValueError("time is not finite")
    return ch[1:-1], t0, counts


class ShakeUdpBackend(Backend):
    FIELDS = ("type", "host", "port", "sample_rate_hz")

    def __init__(self, port: int, sample_rate_hz: float = 100.0, host: str = "0.0.0.0", channels=None):
        super().__init__()
        self.host, self.port, self.fs_hz = host, int(port), float(sample_rate_hz)
        self.known = set(channels or [])
        self.sock = None

    def start(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind((self.host, self.port))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]

    def poll(self, timeout_s: float) -> list[RawBlock]:
        out = []
        ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout_s))
        if not ready:
            return out
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                break
            self.counters.packets += 1
            try:
                ch, t0, counts = parse_datagram(data)
            except ValueError as exc:
                self.counters.malformed += 1
                self.counters.last_error = f"malformed datagram: {exc}"
                continue
            if self.known and ch not in self.known:
                self.counters.unknown_channel += 1
                self.counters.last_error = f"unknown channel {ch!r}"
                continue
            out.append(RawBlock(ch, t0, self.fs_hz, counts))
        return out

    def stop(self):
        if self.sock:
            self.sock.close()
