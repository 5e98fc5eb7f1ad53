"""The backend interface: a device that delivers blocks of raw samples stamped by its sample clock."""
from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np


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
    """What a backend received and could not use (reported on /diagnostics)."""
    packets: int = 0
    malformed: int = 0
    unknown_channel: int = 0
    last_error: str = ""
    notes: dict = field(default_factory=dict)


class Backend(abc.ABC):
    """A data-acquisition device. Subclasses take their settings as a validated mapping."""

    #: fields the sensors file may give under ``backend:`` for this type
    FIELDS: tuple = ()

    def __init__(self):
        self.counters = BackendCounters()
        self.finished = False  # True when a finite source (a file) has delivered everything

    @abc.abstractmethod
    def start(self) -> None:
        """Open the device."""

    @abc.abstractmethod
    def poll(self, timeout_s: float) -> list[RawBlock]:
        """Blocks that arrived, waiting at most ``timeout_s``; never raises on bad data."""

    def stop(self) -> None:
        """Close the device."""
