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
    """

    MAX_HELD = 4

    def __init__(self, counters: BackendCounters, max_future_s: float = 60.0, max_past_s: float = 0.0,
                 host_clock=time.time):
        self.counters, self.host_clock = counters, host_clock
        self.max_future_s, self.max_past_s = max_future_s, max_past_s
        self._next = {}   # channel → time just after the last passed sample [s]
        self._held = {}   # channel → candidate blocks that did not continue the stream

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
        keep = []
        for h in self._held.get(channel, []):
            if h.t0_s < t_next:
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
            self._advance(blk.channel, self._end(blk))
            return [blk]
        held = self._held.setdefault(blk.channel, [])
        for h in held:
            if self._continues(self._end(h), blk):
                held.remove(h)
                for other in held:
                    self._drop_held(other)
                held.clear()
                self._next[blk.channel] = self._end(blk)
                return [h, blk]
        held.append(blk)
        if len(held) > self.MAX_HELD:
            self._drop_held(held.pop(0))
        return []
