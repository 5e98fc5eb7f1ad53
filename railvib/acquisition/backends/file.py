"""``file`` backend: replay of recorded CSV, WAV or NPZ files, at real-time pace or as fast as possible.

- CSV: header row, first column the time [s], one column per channel.
- WAV: one channel per WAV channel (names ch0, ch1, ...), values in full-scale units (±1).
- NPZ: an array ``time`` [s] and one array per channel (e.g. the smartphone records of
  shared/data/hsr-station-vibration: ``ax``, ``ay``, ``az`` in m/s²).

Real recordings are not always regular. Time steps are checked against the median step: a step
longer than ``gap_factor`` × median is a gap (the replay jumps, the chunker flags it); the
jitter of the remaining steps is removed by linear interpolation onto the regular grid of the
mean rate of each gap-free segment. How much was resampled is reported in ``counters.notes``.
Stamps are ``epoch_s`` (sensors file; default 0) plus the file's time column.
"""
from __future__ import annotations

import pathlib
import time

import numpy as np

from railvib.acquisition.backends.base import Backend, RawBlock
from railvib.io.tabular import RecordError


def load_table(path: pathlib.Path) -> tuple[np.ndarray, dict]:
    """(time [s], {channel: values}) of a CSV, WAV or NPZ file; RecordError naming the problem."""
    suffix = path.suffix.lower()
    if not path.is_file():
        raise RecordError(f"{path}: no such file")
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as d:
                arrays = {k: np.asarray(d[k], dtype=np.float64) for k in d.files}
        except (OSError, ValueError) as exc:
            raise RecordError(f"{path}: not a readable NPZ file: {exc}") from None
        if "time" not in arrays:
            raise RecordError(f"{path}: no array 'time' (seconds) in {sorted(arrays)}")
        t = arrays.pop("time")
        for k, a in arrays.items():
            if a.shape != t.shape:
                raise RecordError(f"{path}: array {k!r} has shape {a.shape}, 'time' has {t.shape}")
        return t, arrays
    if suffix == ".wav":
        from scipy.io import wavfile
        try:
            fs, data = wavfile.read(path)
        except (OSError, ValueError) as exc:
            raise RecordError(f"{path}: not a readable WAV file: {exc}") from None
        data = data.reshape(data.shape[0], -1)
        full = float(np.iinfo(data.dtype).max) + 1 if np.issubdtype(data.dtype, np.integer) else 1.0
        return np.arange(data.shape[0]) / fs, {f"ch{i}": data[:, i] / full for i in range(data.shape[1])}
    if suffix == ".csv":
        import csv
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        if len(rows) < 3:
            raise RecordError(f"{path}: expected a header row and at least two data rows")
        header = [h.strip() for h in rows[0]]
        try:
            data = np.array([[float(x) for x in r] for r in rows[1:]])
        except ValueError:
            for i, r in enumerate(rows[1:]):
                for j, x in enumerate(r):
                    try:
                        float(x)
                    except ValueError:
                        raise RecordError(f"{path}: line {i + 2}, column {header[j]!r}: {x!r} is not a number") from None
            raise RecordError(f"{path}: rows of unequal length") from None
        return data[:, 0], {h: data[:, j + 1] for j, h in enumerate(header[1:])}
    raise RecordError(f"{path}: unknown file type {suffix!r}; expected .csv, .wav or .npz")


def regularise(t: np.ndarray, channels: dict, gap_factor: float = 1.5):
    """Split at gaps and resample each segment onto its mean-rate regular grid.

    Returns (fs_hz, [(t0_s, {channel: values}), ...], notes).
    """
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise RecordError("time column: expected at least two finite values")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise RecordError(f"time column: sample {k + 1} ({t[k + 1]!r} s) does not increase")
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
        self.fs_hz, self._segments, notes = regularise(t, ch, self.gap_factor)
        self.counters.notes.update(notes)
        self.channels = sorted(ch)
        self._duration = t[-1] - t[0] + 1.0 / self.fs_hz
        self._t_first = float(t[0])
        self._lap = 0
        self._seg, self._pos = 0, 0
        self._wall0 = self._clock()

    def _now_file_time(self) -> float:
        """How far the replay should be, in file time [s]."""
        if self.pace == "fast":
            return float("inf")
        return self._t_first + (self._clock() - self._wall0)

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
