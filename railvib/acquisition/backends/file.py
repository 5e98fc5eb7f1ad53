"""``file`` backend: replay of recorded CSV, WAV, NPZ, miniSEED or SAC files, at real-time pace or as fast as possible.

- CSV: header row, first column the time [s], one column per channel.
- WAV: one channel per WAV channel (names ch0, ch1, ...), values in full-scale units (±1; 8-bit PCM centred on 128).
- NPZ: an array ``time`` [s] and one array per channel (e.g. the smartphone records of
  shared/data/hsr-station-vibration: ``ax``, ``ay``, ``az`` in m/s²).

Real recordings are not always regular. Time steps are checked against the median step: a step
longer than ``gap_factor`` × median is a gap (the replay jumps, the chunker flags it); the
jitter of the remaining steps is removed by linear interpolation onto the regular grid of the
mean rate of each gap-free segment. How much was resampled is reported in ``counters.notes``.
Stamps are ``epoch_s`` (sensors file; default 0) plus the file's time column.

- miniSEED, SAC (:func:`railvib.io.tabular.read_seismic`): one channel per trace, named by its SEED
  id ``NET.STA.LOC.CHA``, at the file's own start times and rates (not resampled, ``epoch_s`` not
  added); a gap stays a gap (the chunker flags FLAG_GAP), where traces overlap the first data are
  kept; both are listed in ``counters.notes`` (``gaps``, ``overlaps``, ``file_problems``). With
  ``response_file`` (StationXML) the counts are divided by each channel's overall sensitivity
  (:mod:`railvib.acquisition.response`), and the sensors file calibrates them as plain m/s or m/s².
All three are read by the validated reader :func:`railvib.io.tabular.read_columns`; a restarted replay
can resume where it stopped (:class:`railvib.acquisition.driver.Acquisition`, ``state_path``).
"""
from __future__ import annotations

import pathlib
import time

import numpy as np

from railvib.acquisition.backends.base import Backend, RawBlock
from railvib.io.tabular import SEISMIC_SUFFIXES, RecordError, read_columns, read_seismic


def load_table(path, problems: list | None = None) -> tuple[np.ndarray, dict]:
    """(time [s], {channel: values}) of a CSV, WAV or NPZ file (the validated reader
    :func:`railvib.io.tabular.read_columns`); RecordError naming the problem; ``problems`` gets what
    was read but not as the file says (a WAV cut short)."""
    t, names, values = read_columns(path, problems)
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
        raise RecordError(f"{source}: sample {k + 1} ({float(t[k + 1])!r} s) does not increase")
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
    """Replays a recording; every channel is a list of regular segments (t0 [s], fs [Hz], values)
    played by its own cursor, so channels of a seismic file may have their own rates and gaps."""
    FIELDS = ("type", "path", "pace", "loop", "epoch_s", "block_s", "gap_factor", "response_file",
              "response_frequency_hz")

    def __init__(self, path, pace: str = "realtime", loop: bool = False, epoch_s: float = 0.0,
                 block_s: float = 0.05, gap_factor: float = 1.5, response_file: str | None = None,
                 response_frequency_hz: float | None = None, calibrations=None, calibration_fields=None,
                 clock=time.monotonic):
        super().__init__()
        if pace not in ("realtime", "fast"):
            raise ValueError(f"pace {pace!r}: expected realtime or fast")
        self.path, self.pace, self.loop, self.epoch_s = pathlib.Path(path), pace, loop, epoch_s
        self.block_s, self.gap_factor, self._clock = block_s, gap_factor, clock
        self.response_file, self.response_frequency_hz = response_file, response_frequency_hz
        self._cal_cfg, self._cal_fields = calibrations or {}, calibration_fields or {}
        self._streams = {}    # channel → [(t0 file time [s], fs [Hz], values), ...]
        self.problems = []    # what the reader found in the file (gaps, overlaps), one line each

    def start(self):
        if self.path.suffix.lower() in SEISMIC_SUFFIXES:
            self._start_seismic()
        else:
            t, ch = load_table(self.path, self.problems)
            self.fs_hz, segments, notes = regularise(t, ch, self.gap_factor, source=str(self.path))
            self.counters.notes.update(notes)
            if self.problems:   # a WAV cut short: on /diagnostics (WARN) and in the log
                self.counters.notes["file_problems"] = "; ".join(self.problems[:4])
                self.counters.last_error = self.problems[0]
            self._streams = {k: [(t0, self.fs_hz, data[k]) for t0, data in segments] for k in sorted(ch)}
            self._offset = self.epoch_s
        self.channels = sorted(self._streams)
        ends = [t0 + v.size / fs for segs in self._streams.values() for t0, fs, v in segs]
        self._t_first = min(segs[0][0] for segs in self._streams.values())
        self._duration = max(ends) - self._t_first
        self._cur = {k: [0, 0, 0] for k in self.channels}   # channel → [segment, position, lap]
        self._pace0 = self._t_first   # file time at which the realtime pace started [s]
        self._wall0 = self._clock()

    def _start_seismic(self):
        """miniSEED / SAC: their own stamps and rates (``epoch_s`` is not added); counts scaled by
        the StationXML response when ``response_file`` is given."""
        segs, self.problems = read_seismic(self.path)
        self._offset = 0.0
        scale, notes = {}, []
        if self.response_file:
            from railvib.acquisition.response import channel_response, check_calibrations, load_inventory
            inv = load_inventory(self.response_file)
            resp = {cid: channel_response(inv, cid, s[0].t0_s, self.response_frequency_hz, source=self.response_file)
                    for cid, s in segs.items() if not self._cal_cfg or cid in self._cal_cfg}
            check_calibrations(resp, self._cal_cfg, self._cal_fields)
            scale = {cid: 1.0 / r.counts_per_unit for cid, r in resp.items()}
            notes = [r.note() for r in resp.values()]
        self._streams = {cid: [(g.t0_s, g.fs_hz, g.values * scale.get(cid, 1.0)) for g in s] for cid, s in segs.items()}
        gaps = sum(": gap of " in p for p in self.problems)
        self.counters.notes.update({"gaps": gaps, "overlaps": len(self.problems) - gaps})
        if self.problems:
            self.counters.notes["file_problems"] = "; ".join(self.problems[:4]) + (" ..." if len(self.problems) > 4 else "")
        if notes:
            self.counters.notes["response"] = "; ".join(notes)

    def identity(self) -> dict:
        """What makes a replay position valid: the file's resolved path, size and mtime."""
        st = self.path.stat()
        return {"path": str(self.path.resolve()), "size": st.st_size, "mtime_ns": st.st_mtime_ns}

    def seek(self, stamp_s: float) -> None:
        """Continue the replay at the sample stamped ``stamp_s`` (``epoch_s`` + file time [s] for CSV,
        WAV and NPZ; the file's own time for miniSEED and SAC; lap included when looping); the
        realtime pace continues from there."""
        ft = stamp_s - self._offset
        lap = int((ft - self._t_first) // self._duration) if self.loop and ft >= self._t_first else 0
        rel = ft - lap * self._duration
        for ch, segs in self._streams.items():
            cur = self._cur[ch] = [len(segs), 0, lap]
            for i, (t0, fs, v) in enumerate(segs):
                k = int(round((rel - t0) * fs))
                if k < v.size:
                    cur[0], cur[1] = i, max(0, k)
                    break
            if cur[0] >= len(segs) and self.loop:
                cur[0], cur[2] = 0, lap + 1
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
        rows = 0
        for ch in self.channels:
            segs, cur = self._streams[ch], self._cur[ch]
            budget = 200 if self.pace == "fast" else 10 ** 9  # blocks per poll and channel when fast
            n = 0
            while cur[0] < len(segs) and budget > 0:
                t0, fs, data = segs[cur[0]]
                n_block = max(1, int(round(self.block_s * fs)))
                start_t = t0 + cur[1] / fs + cur[2] * self._duration
                if self.pace == "realtime" and start_t + n_block / fs > limit:
                    break
                stop = min(data.size, cur[1] + n_block)
                out.append(RawBlock(ch, self._offset + start_t, fs, data[cur[1]:stop]))
                cur[1] = stop
                budget -= 1
                n += 1
                if cur[1] >= data.size:
                    cur[0], cur[1] = cur[0] + 1, 0
                    if cur[0] >= len(segs) and self.loop:
                        cur[0], cur[2] = 0, cur[2] + 1
            rows = max(rows, n)
        self.counters.packets += rows
        if all(self._cur[ch][0] >= len(self._streams[ch]) for ch in self.channels):
            self.finished = True
        return out
