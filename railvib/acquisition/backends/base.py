"""The backend interface: a device that delivers blocks of raw samples stamped by its sample clock.

Also what every streaming backend (UDP, serial) shares: :class:`TimeGuard`, the plausibility
check of a block's time against the stream and the host clock, and :class:`DeviceError`, a
device that cannot be opened (exit code 2, one line naming the sensors-file field).
"""
from __future__ import annotations

import abc
import time
from dataclasses import dataclass, field

import numpy as np

from railvib.config import ConfigError


class DeviceError(ConfigError):
    """A device that cannot be opened as configured; names the sensors-file field.

    ``path`` (the sensors file) may be added later by :meth:`with_path`.
    """

    def __init__(self, field_name: str, message: str, path: str = ""):
        self.path, self.field, self.expected, self.message = str(path), field_name, message, message
        where = f"{path}: field '{field_name}'" if path else f"field '{field_name}'"
        ValueError.__init__(self, f"{where}: {message}")

    def with_path(self, path) -> "DeviceError":
        return DeviceError(self.field, self.message, str(path))


@dataclass
class RawBlock:
    """Consecutive raw samples of one device channel.

    ``t0_s`` is the time of the first sample on the device's sample clock [s] (epoch seconds
    where the device knows absolute time); ``values`` are raw (counts, or physical units for files).
    """
    channel: str
    t0_s: float
    fs_hz: float
    values: np.ndarray


@dataclass
class BackendCounters:
    """What a backend received and could not use (reported on /diagnostics).

    ``dropped`` counts blocks dropped for an implausible time, per reason (``time_future``,
    ``time_past``, ``time_overlap``, ``time_jump``); ``os_dropped`` is the kernel's count of
    datagrams dropped because the socket's receive buffer was full.
    """
    packets: int = 0
    malformed: int = 0
    unknown_channel: int = 0
    clock_jumps: int = 0       # jumps of the sender's clock detected, its blocks re-stamped (TimeGuard)
    last_error: str = ""
    notes: dict = field(default_factory=dict)
    dropped: dict = field(default_factory=dict)
    os_dropped: int = 0

    def drop(self, reason: str, message: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        self.last_error = message


class Backend(abc.ABC):
    """A data-acquisition device. Subclasses take their settings as a validated mapping."""

    #: fields the sensors file may give under ``backend:`` for this type
    FIELDS: tuple = ()

    def __init__(self):
        self.counters = BackendCounters()
        self.finished = False  # True when a finite source (a file) has delivered everything

    @abc.abstractmethod
    def start(self) -> None:
        """Open the device; DeviceError (or another ValueError) naming the problem if it cannot."""

    @abc.abstractmethod
    def poll(self, timeout_s: float) -> list[RawBlock]:
        """Blocks that arrived, waiting at most ``timeout_s``; never raises on bad data."""

    def stop(self) -> None:
        """Close the device."""


#: sensors-file fields of the streaming backends' time guard (with their defaults)
GUARD_FIELDS = ("max_future_s", "max_past_s")


class TimeGuard:
    """Plausibility of each block's time, per channel, before it reaches the chunker.

    A block is dropped (counted per reason in ``counters.dropped``) without moving the stream:

    - ``time_future``: its last sample is more than ``max_future_s`` ahead of the host clock;
    - ``time_past``: its first sample is more than ``max_past_s`` behind the host clock
      (0: not checked, for devices without absolute time);
    - ``time_overlap``: it lies wholly within what the stream already delivered;
    - ``time_jump``: it does not continue the stream (a gap, a jump, a partial overlap) and no
      later block continues it. Such a block is held back as a candidate (at most
      :data:`MAX_HELD` per channel): when a later block continues it, the device really moved on
      (samples lost in transport, its clock set) and both pass; a candidate the stream overtakes,
      or the oldest when there are too many, is dropped. The first block of a stream is held the
      same way, so a lone stray datagram can neither set the stream's origin nor push it ahead.

    With ``sender_clock`` (stamps from the sender's wall clock: the UDP Shake, SeedLink), a confirmed
    jump that the host clock does not confirm is the **sender's clock** jumping (its NTP
    stepping, a reboot's clock): the stamps moved by Δ while the host clock moved by e since the
    stream's last block, |Δ − e| > :data:`CLOCK_JUMP_TOLERANCE_S`. Its blocks are then re-stamped onto
    the stream's own clock (they continue it, at its rate) and so are the following ones while the
    sender's offset lasts; when its stamps meet the stream again, the offset ends. Each jump counts in
    ``counters.clock_jumps`` (a WARN on /diagnostics) with the offset in ``last_error``: the data is
    kept, the wrong stamps flagged.
    """

    #: a jump of the stamps this far from the host clock's advance is the sender's clock [s]
    CLOCK_JUMP_TOLERANCE_S = 0.5

    MAX_HELD = 4

    def __init__(self, counters: BackendCounters, max_future_s: float = 60.0, max_past_s: float = 0.0,
                 host_clock=time.time, sender_clock: bool = False):
        self.counters, self.host_clock = counters, host_clock
        # the stamps are the sender's wall clock (a Shake's NTP time): its jumps are judged against the
        # host's; False for a device that counts samples (a serial ADC's index: a jump is a real gap)
        self.sender_clock = sender_clock
        self.max_future_s, self.max_past_s = max_future_s, max_past_s
        self._next = {}   # channel → time just after the last passed sample [s]
        self._held = {}   # channel → candidate blocks that did not continue the stream
        self._host = {}   # channel → host clock when its stream last advanced [s]
        self._offset = {}  # channel → the sender clock's offset being corrected [s] (0: none)
        self._origin = {}  # channel → (stream time, host time) of its first passed block [s]
        self._held_at = {}  # id of a held block → the host clock at its arrival [s]

    @staticmethod
    def _end(blk: RawBlock) -> float:
        return blk.t0_s + blk.values.size / blk.fs_hz

    @staticmethod
    def _continues(t_next: float, blk: RawBlock) -> bool:
        return abs(blk.t0_s - t_next) <= 0.5 / blk.fs_hz

    def held(self) -> int:
        """Candidate blocks waiting for confirmation, all channels."""
        return sum(len(v) for v in self._held.values())

    def _drop_held(self, blk: RawBlock) -> None:
        self.counters.drop("time_jump", f"{blk.channel}: block at t = {blk.t0_s!r} s did not continue the stream "
                           "and nothing continued it; dropped")

    def _advance(self, channel: str, t_next: float) -> None:
        self._next[channel] = t_next
        self._host[channel] = self.host_clock()
        keep = []
        for h in self._held.get(channel, []):
            if h.t0_s < t_next:
                self._held_at.pop(id(h), None)
                self._drop_held(h)
            else:
                keep.append(h)
        self._held[channel] = keep

    def check(self, blk: RawBlock) -> list[RawBlock]:
        """The blocks that may pass now (0, 1, or a confirmed candidate and this one)."""
        now = self.host_clock()
        if not (self._end(blk) <= now + self.max_future_s):
            self.counters.drop("time_future", f"{blk.channel}: block at t = {blk.t0_s!r} s is more than "
                               f"{self.max_future_s:g} s ahead of the host clock; dropped")
            return []
        if self.max_past_s > 0 and blk.t0_s < now - self.max_past_s:
            self.counters.drop("time_past", f"{blk.channel}: block at t = {blk.t0_s!r} s is more than "
                               f"{self.max_past_s:g} s behind the host clock; dropped")
            return []
        nxt = self._next.get(blk.channel)
        if nxt is not None and self._end(blk) <= nxt + 0.5 / blk.fs_hz:
            self.counters.drop("time_overlap", f"{blk.channel}: block at t = {blk.t0_s!r} s repeats samples "
                               "already delivered; dropped")
            return []
        if nxt is not None and self._continues(nxt, blk):
            if self._offset.get(blk.channel):
                self._offset[blk.channel] = 0.0
                self.counters.last_error = (f"{blk.channel}: the sender's clock is back on the stream's at "
                                            f"t = {blk.t0_s!r} s")
            self._advance(blk.channel, self._end(blk))
            return [blk]
        off = self._offset.get(blk.channel, 0.0)
        if nxt is not None and off and self._continues(nxt, RawBlock(blk.channel, blk.t0_s - off, blk.fs_hz, blk.values)):
            out = RawBlock(blk.channel, nxt, blk.fs_hz, blk.values)        # the sender's offset still on
            self._advance(blk.channel, self._end(out))
            return [out]
        held = self._held.setdefault(blk.channel, [])
        for h in held:
            if self._continues(self._end(h), blk):
                held.remove(h)
                for other in held:
                    self._held_at.pop(id(other), None)
                    self._drop_held(other)
                held.clear()
                arrived = self._held_at.pop(id(h), now)
                if nxt is not None and self.sender_clock and self._realtime(blk.channel, now):
                    jump = h.t0_s - nxt
                    # the host's time from the stream's last block to the candidate's arrival, less its
                    # own length (it arrives once its samples are taken): what a real gap would be
                    elapsed = arrived - self._host.get(blk.channel, arrived) - h.values.size / h.fs_hz
                    if abs(jump - elapsed) > self.CLOCK_JUMP_TOLERANCE_S:
                        # the stamps jumped, the host's time did not: the sender's clock; re-stamped
                        self.counters.clock_jumps += 1
                        self.counters.last_error = (
                            f"{blk.channel}: the sender's clock jumped by {jump:+.3f} s at t = {nxt!r} s (the host's "
                            f"advanced {elapsed:.3f} s): its blocks re-stamped on the stream's own clock")
                        self._offset[blk.channel] = jump
                        a = RawBlock(h.channel, nxt, h.fs_hz, h.values)
                        b = RawBlock(blk.channel, self._end(a), blk.fs_hz, blk.values)
                        self._advance(blk.channel, self._end(b))
                        return [a, b]
                self._next[blk.channel] = self._end(blk)
                self._host[blk.channel] = now
                self._origin.setdefault(blk.channel, (h.t0_s, arrived))
                return [h, blk]
        held.append(blk)
        self._held_at[id(blk)] = now
        if len(held) > self.MAX_HELD:
            old = held.pop(0)
            self._held_at.pop(id(old), None)
            self._drop_held(old)
        return []

    def _realtime(self, channel: str, now: float) -> bool:
        """Whether the stream has run at the host clock's pace since its start (a live device, not a
        replay faster than real time), over at least 2 s: only then can the host clock judge its stamps."""
        o = self._origin.get(channel)
        if o is None:
            return False
        host = now - o[1]
        return host > 2.0 and abs((self._next[channel] - o[0]) - host) < max(1.0, 0.1 * host)
