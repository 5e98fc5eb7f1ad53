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
GUARD_FIELDS = ("max_future_s", "max_past_s", "max_jump_s")


class TimeGuard:
    """Plausibility of each block's time, per channel, before it reaches the chunker.

    A block is dropped (counted per reason in ``counters.dropped``) without moving the stream:

    - ``time_future``: its last sample is more than ``max_future_s`` ahead of the host clock;
    - ``time_past``: its first sample is more than ``max_past_s`` behind the host clock
      (0: not checked, for devices without absolute time);
    - ``time_overlap``: it lies wholly within what the stream already delivered;
    - ``time_jump``: it starts more than ``max_jump_s`` away from where the stream stands and
      the next block does not continue it. A jump is held back one block: when the next block
      continues the held one, the device's clock really moved and both pass. The first block of
      a stream is held the same way, so a lone stray datagram cannot set the stream's origin.
    """

    def __init__(self, counters: BackendCounters, max_future_s: float = 60.0, max_past_s: float = 0.0,
                 max_jump_s: float = 10.0, host_clock=time.time):
        self.counters, self.host_clock = counters, host_clock
        self.max_future_s, self.max_past_s, self.max_jump_s = max_future_s, max_past_s, max_jump_s
        self._next = {}   # channel → time just after the last passed sample [s]
        self._held = {}   # channel → a block that jumped, waiting for confirmation

    @staticmethod
    def _continues(t_next: float, blk: RawBlock) -> bool:
        return abs(blk.t0_s - t_next) <= 0.5 / blk.fs_hz

    def check(self, blk: RawBlock) -> list[RawBlock]:
        """The blocks that may pass now (0, 1 or 2: a confirmed held block and this one)."""
        n_s = blk.values.size / blk.fs_hz
        now = self.host_clock()
        if not (blk.t0_s + n_s <= now + self.max_future_s):
            self.counters.drop("time_future", f"{blk.channel}: block at t = {blk.t0_s!r} s is more than "
                               f"{self.max_future_s:g} s ahead of the host clock; dropped")
            return []
        if self.max_past_s > 0 and blk.t0_s < now - self.max_past_s:
            self.counters.drop("time_past", f"{blk.channel}: block at t = {blk.t0_s!r} s is more than "
                               f"{self.max_past_s:g} s behind the host clock; dropped")
            return []
        nxt = self._next.get(blk.channel)
        held = self._held.pop(blk.channel, None)
        if held is not None:
            if self._continues(held.t0_s + held.values.size / held.fs_hz, blk):
                self._next[blk.channel] = blk.t0_s + n_s
                return [held, blk]
            self.counters.drop("time_jump", f"{held.channel}: block at t = {held.t0_s!r} s jumped away from the "
                               "stream and was not continued; dropped")
        if nxt is not None and blk.t0_s + n_s <= nxt + 0.5 / blk.fs_hz:
            self.counters.drop("time_overlap", f"{blk.channel}: block at t = {blk.t0_s!r} s repeats samples "
                               "already delivered; dropped")
            return []
        if nxt is None or abs(blk.t0_s - nxt) > self.max_jump_s:
            self._held[blk.channel] = blk
            return []
        self._next[blk.channel] = max(nxt, blk.t0_s + n_s)
        return [blk]
