"""Cutting calibrated samples of one sensor into chunks, with gap, clipping and NaN flags.

Samples are placed by their sample-clock index, idx = round((t − t_origin) · fs), so stamps come
from the device clock, never from arrival time. A chunk holds ``chunk_len`` samples of every
axis. When all axes jump forward together (samples lost on the device or in transport) the
partial chunk is flushed and the next chunk starts after the gap with FLAG_GAP and the number of
missing samples; when one axis of several lags, its missing samples are NaN and the chunk is
flagged INVALID (consumers exclude it). A changed sample rate flushes and restarts the stream
with FLAG_RATE_CHANGE. Samples that arrive for times already emitted are dropped and counted.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FLAG_GAP, FLAG_CLIPPED, FLAG_INVALID, FLAG_RATE_CHANGE = 1, 2, 4, 8


@dataclass
class Chunk:
    """One chunk of one sensor: ``samples`` [n_axes, n] in SI, ``t0_s`` the first sample's time."""
    sensor_id: str
    t0_s: float
    fs_hz: float
    samples: np.ndarray
    sequence: int
    flags: int = 0
    gap_samples: int = 0


@dataclass
class ChunkerStats:
    chunks: int = 0
    samples: int = 0
    gaps: int = 0
    gap_samples: int = 0
    clipped_chunks: int = 0
    invalid_chunks: int = 0
    late_samples_dropped: int = 0
    rate_changes: int = 0
    last_rate_change: tuple = field(default=())


class Chunker:
    """Chunks of one sensor with axes ``axes``, ``chunk_s`` long (at the sensor's sample rate)."""

    def __init__(self, sensor_id: str, axes, chunk_s: float = 0.05):
        self.sensor_id, self.axes, self.chunk_s = sensor_id, list(axes), chunk_s
        self.stats = ChunkerStats()
        self.sequence = 0
        self.fs_hz = None
        self._pending_flags = 0
        self._pending_gap = 0
        self._reset_stream()

    def _reset_stream(self):
        self._origin = None       # time of index 0 [s]
        self._start = 0           # index of the first buffered sample
        self._buf = {a: [] for a in self.axes}    # list of (index, values) per axis
        self._next = {a: None for a in self.axes}  # next expected index per axis
        self._clipped = False

    @property
    def chunk_len(self) -> int:
        return max(1, int(round(self.chunk_s * self.fs_hz)))

    def push(self, axis: str, t0_s: float, fs_hz: float, values, clipped: bool = False) -> list[Chunk]:
        """Add calibrated samples of one axis; returns the chunks that became complete."""
        if axis not in self._buf:
            raise KeyError(f"sensor {self.sensor_id}: unknown axis {axis!r}")
        out = []
        values = np.asarray(values, dtype=np.float64)
        if self.fs_hz is not None and abs(fs_hz - self.fs_hz) > 1e-6 * self.fs_hz:
            out += self.flush()
            self.stats.rate_changes += 1
            self.stats.last_rate_change = (self.fs_hz, fs_hz)
            self._pending_flags |= FLAG_RATE_CHANGE
            self._reset_stream()
        self.fs_hz = fs_hz
        if self._origin is None:
            self._origin = t0_s
        idx = int(round((t0_s - self._origin) * fs_hz))
        nxt = self._next[axis]
        if nxt is not None and idx < nxt:  # overlaps what we already have: drop the old part
            cut = nxt - idx
            self.stats.late_samples_dropped += min(cut, values.size)
            values, idx = values[cut:], nxt
            if values.size == 0:
                return out
        if nxt is not None and idx > nxt:
            gap = idx - nxt
            if self._all_axes_jump(axis):
                out += self._flush_partial()
                self._start = idx
                for a in self.axes:
                    self._next[a] = idx
                self._pending_flags |= FLAG_GAP
                self._pending_gap += gap
                self.stats.gaps += 1
                self.stats.gap_samples += gap
            else:
                self._buf[axis].append((nxt, np.full(gap, np.nan)))
                self.stats.gaps += 1
                self.stats.gap_samples += gap
        elif nxt is None and idx > self._start and all(self._next[a] is None for a in self.axes):
            self._start = idx
        self._buf[axis].append((idx, values))
        self._next[axis] = idx + values.size
        self._clipped |= clipped
        out += self._emit_complete()
        return out

    def _all_axes_jump(self, axis) -> bool:
        """True when every axis stands at the same position: the whole device lost samples."""
        return all(self._next[a] == self._next[axis] for a in self.axes)

    def _available(self) -> int:
        ends = [self._next[a] for a in self.axes]
        if any(e is None for e in ends):
            return 0
        return min(ends) - self._start

    def _take(self, n) -> np.ndarray:
        block = np.full((len(self.axes), n), np.nan)  # an axis without data here stays NaN
        lo, hi = self._start, self._start + n
        for i, a in enumerate(self.axes):
            keep = []
            for start, vals in self._buf[a]:
                end = start + vals.size
                if end <= lo:
                    continue
                s0, s1 = max(start, lo), min(end, hi)
                if s1 > s0:
                    block[i, s0 - lo:s1 - lo] = vals[s0 - start:s1 - start]
                if end > hi:
                    keep.append((start, vals))
            self._buf[a] = keep
        self._start = hi
        return block

    def _make(self, block) -> Chunk:
        flags = self._pending_flags
        if self._clipped:
            flags |= FLAG_CLIPPED
            self.stats.clipped_chunks += 1
        if not np.isfinite(block).all():
            flags |= FLAG_INVALID
            self.stats.invalid_chunks += 1
        ch = Chunk(self.sensor_id, self._origin + (self._start - block.shape[1]) / self.fs_hz, self.fs_hz,
                   block, self.sequence, flags, self._pending_gap)
        self.sequence += 1
        self._pending_flags, self._pending_gap, self._clipped = 0, 0, False
        self.stats.chunks += 1
        self.stats.samples += block.shape[1]
        return ch

    def _emit_complete(self) -> list[Chunk]:
        out = []
        n = self.chunk_len
        while self._available() >= n:
            out.append(self._make(self._take(n)))
        return out

    def _flush_partial(self) -> list[Chunk]:
        n = self._available()
        return [self._make(self._take(n))] if n > 0 else []

    def flush(self) -> list[Chunk]:
        """Emit everything complete plus the partial chunk (end of stream, rate change)."""
        if self.fs_hz is None:
            return []
        return self._emit_complete() + self._flush_partial()
