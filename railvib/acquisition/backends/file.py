"""``file`` backend: replay of recorded CSV, WAV or NPZ files, at real-time pace or as fast as possible.

- CSV: header row, first column the time [s], one column per channel.
- WAV: one channel per WAV channel (names ch0, ch1, ...), values in full-scale units (±1; 8-bit PCM centred on 128).
- NPZ: an array ``time`` [s] and one array per channel (e.g. the smartphone records of
  shared/data/hsr-station-vibration: ``ax``, ``ay``, ``az`` in m/s²).

Real recordings are not always regular. Time steps are checked against the median step: a step
longer than ``gap_factor`` × median is a gap (the replay jumps, the chunker flags it); the
jitter of the remaining steps is removed by linear interpolation onto the regular grid of the
mean rate of each gap-free segment. How much was resampled is reported in ``counters.notes``.
Stamps are ``epoch_s`` (sensors file; default 0) plus the file's time column.
All three are read by the validated reader :func:`railvib.io.tabular.read_columns`; a restarted replay
can resume where it stopped (:class:`railvib.acquisition.driver.Acquisition`, ``state_path``).
"""
from __future__ import annotations

import pathlib
import time

import numpy as np

from railvib.acquisition.backends.base import Backend, RawBlock
from railvib.io.tabular import RecordError, read_columns


def load_table(path) -> tuple[np.ndarray, dict]:
    """(time [s], {channel: values}) of a CSV, WAV or NPZ file (the validated reader
    :func:`railvib.io.tabular.read_columns`); RecordError naming the problem."""
    t, names, values = read_columns(path)
    return t, dict(zip(names, values))


def regularise(t: np.ndarray, channels: dict, gap_factor: float = 1.5, source: str = "time column"):
    """Split at gaps and resample each segment onto its mean-rate regular grid.

    Returns (fs_hz, [(t0_s, {channel: values}), ...], notes); RecordError naming ``source``.
    """
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise RecordError(f"{source}: expected at least two finite time values")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise RecordError(f"{source}: sample {k + 1} ({t[k + 1]!r} s) does not increase")
    if not np.all(np.isfinite(dt)):
        raise RecordError(f"{source}: time steps are not finite")
    med = float(np.median(dt))
    cuts = np.flatnonzero(dt > gap_factor * med) + 1
    bounds = np.concatenate([[0], cuts, [t.size]])
    segs = [(bounds[i], bounds[i + 1]) for i in range(bounds.size - 1) if bounds[i + 1] - bounds[i] >= 2]
    # one rate for the file: the mean step over the gap-free segments
    n_steps = sum(b - a - 1 for a, b in segs)
    fs = n_steps / sum(t[b - 1] - t[a] for a, b in segs)
    out = []
    max_jitter = 0.0
    for a, b in segs:
        ts = t[a:b]
        n = int(np.floor((ts[-1] - ts[0]) * fs)) + 1
        grid = ts[0] + np.arange(n) / fs
        max_jitter = max(max_jitter, float(np.max(np.abs(ts - (ts[0] + np.arange(ts.size) / fs)))) * fs)
        out.append((float(ts[0]), {k: np.interp(grid, ts, v[a:b]) for k, v in channels.items()}))
    notes = {"median_step_s": med, "min_step_s": float(dt.min()), "max_step_s": float(dt.max()),
             "gaps": int(cuts.size), "resampled_to_hz": fs,
             "max_clock_offset_samples": max_jitter}
    return fs, out, notes


class FileBackend(Backend):
    FIELDS = ("type", "path", "pace", "loop", "epoch_s", "block_s", "gap_factor")

    def __init__(self, path, pace: str = "realtime", loop: bool = False, epoch_s: float = 0.0,
                 block_s: float = 0.05, gap_factor: float = 1.5, clock=time.monotonic):
        super().__init__()
        if pace not in ("realtime", "fast"):
            raise ValueError(f"pace {pace!r}: expected realtime or fast")
        self.path, self.pace, self.loop, self.epoch_s = pathlib.Path(path), pace, loop, epoch_s
        self.block_s, self.gap_factor, self._clock = block_s, gap_factor, clock
        self._segments = []

    def start(self):
        t, ch = load_table(self.path)
        self.fs_hz, self._segments, notes = regularise(t, ch, self.gap_factor, source=str(self.path))
        self.counters.notes.update(notes)
        self.channels = sorted(ch)
        self._duration = t[-1] - t[0] + 1.0 / self.fs_hz
        self._t_first = float(t[0])
        self._lap = 0
        self._seg, self._pos = 0, 0
        self._pace0 = self._t_first   # file time at which the realtime pace started [s]
        self._wall0 = self._clock()

    def identity(self) -> dict:
        """What makes a replay position valid: the file's resolved path, size and mtime."""
        st = self.path.stat()
        return {"path": str(self.path.resolve()), "size": st.st_size, "mtime_ns": st.st_mtime_ns}

    def seek(self, stamp_s: float) -> None:
        """Continue the replay at the sample stamped ``stamp_s`` (``epoch_s`` + file time [s],
        lap included when looping); the realtime pace continues from there."""
        ft = stamp_s - self.epoch_s
        lap = int((ft - self._t_first) // self._duration) if self.loop and ft >= self._t_first else 0
        rel = ft - lap * self._duration
        self._lap, self._seg, self._pos = lap, len(self._segments), 0
        for i, (t0, data) in enumerate(self._segments):
            k = int(round((rel - t0) * self.fs_hz))
            if k < next(iter(data.values())).size:
                self._seg, self._pos = i, max(0, k)
                break
        if self._seg >= len(self._segments) and self.loop:
            self._seg, self._lap = 0, lap + 1
        self._pace0 = max(ft, self._t_first)
        self._wall0 = self._clock()

    def _now_file_time(self) -> float:
        """How far the replay should be, in file time [s]."""
        if self.pace == "fast":
            return float("inf")
        return self._pace0 + (self._clock() - self._wall0)

    def poll(self, timeout_s: float) -> list[RawBlock]:
        out = []
        limit = self._now_file_time()
        if self.pace == "realtime" and timeout_s > 0:
            time.sleep(min(timeout_s, self.block_s))
            limit = self._now_file_time()
        n_block = max(1, int(round(self.block_s * self.fs_hz)))
        budget = 200 if self.pace == "fast" else 10 ** 9  # blocks per poll when fast
        while self._seg < len(self._segments) and budget > 0:
            t0, data = self._segments[self._seg]
            n_total = next(iter(data.values())).size
            start_t = t0 + self._pos / self.fs_hz + self._lap * self._duration
            if self.pace == "realtime" and start_t + n_block / self.fs_hz > limit:
                break
            stop = min(n_total, self._pos + n_block)
            for name in self.channels:
                out.append(RawBlock(name, self.epoch_s + start_t, self.fs_hz, data[name][self._pos:stop]))
            self.counters.packets += 1
            self._pos = stop
            budget -= 1
            if self._pos >= n_total:
                self._seg, self._pos = self._seg + 1, 0
                if self._seg >= len(self._segments) and self.loop:
                    self._seg, self._lap = 0, self._lap + 1
        if self._seg >= len(self._segments):
            self.finished = True
        return out
