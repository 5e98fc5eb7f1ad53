"""The device-independent part of the sensor driver: backend → calibration → chunks, plus the
health figures (/diagnostics) per sensor. No ROS here; ``nodes/sensor_driver.py`` publishes.

A device that cannot start (a port in use, a missing serial device, an unreadable file, a channel
of the sensors file that is not in the data) raises :class:`DeviceError` (a ConfigError: the
node exits with code 2) naming the sensors file and its field.

Replay position (file backends): with ``state_path`` the end of the last chunk handed out is kept
in a small JSON file (written atomically about every ``state_period_s`` and at stop); a restarted
replay of the same file (path, size, mtime) resumes there instead of replaying from the start.
"""
from __future__ import annotations

import json
import os
import pathlib
import time
from dataclasses import dataclass

from railvib.acquisition.calibration import ChannelCalibrator
from railvib.acquisition.chunker import Chunk, Chunker
from railvib.acquisition.backends.base import DeviceError
from railvib.acquisition.config import DeviceConfig, make_backend
from railvib.io.tabular import RecordError


@dataclass
class SensorHealth:
    sensor_id: str
    sample_rate_hz: float      # the sensor's sample clock
    throughput_hz: float       # samples per second of wall time since the start (replays: the pace)
    chunks: int
    gaps: int
    gap_samples: int
    clipped_chunks: int
    invalid_chunks: int
    silent_s: float
    rate_changes: int
    late_samples_dropped: int


class Acquisition:
    """Runs one device: ``step()`` polls the backend and returns finished chunks."""

    def __init__(self, cfg: DeviceConfig, backend=None, clock=time.monotonic, state_path: str = "",
                 state_period_s: float = 1.0):
        self.cfg = cfg
        self.state_path = pathlib.Path(state_path) if state_path else None
        self.state_period_s = state_period_s
        self.resumed_at_s = None   # stamp the replay resumed at [s], or None
        self.state_note = ""       # why a state file was not used
        self._end = {}             # sensor id → stamp just after its last chunk handed out [s]
        self._saved_at = None
        self.backend = backend or make_backend(cfg)
        self.clock = clock
        self.route = cfg.channel_map()
        self.chunkers = {s.id: Chunker(s.id, [a.axis for a in s.axes], cfg.chunk_s) for s in cfg.sensors}
        self.sensors = {s.id: s for s in cfg.sensors}
        self._cal_cfg = {a.channel: a.calibration for s in cfg.sensors for a in s.axes}
        self._cals = {}          # channel → ChannelCalibrator (made at the first block's rate)
        self._last_data = {}     # sensor id → monotonic time of last data
        self.unknown_channels = {}

    def start(self):
        try:
            self.backend.start()
        except DeviceError as exc:
            raise exc.with_path(self.cfg.path) from None
        except RecordError as exc:
            raise DeviceError("backend.path", str(exc), self.cfg.path) from None
        except OSError as exc:
            raise DeviceError("backend", f"cannot open the device: {exc}", self.cfg.path) from None
        self._check_channels()
        if self.state_path is not None and hasattr(self.backend, "seek"):
            self._resume()
        now = self.clock()
        self._t_start = now
        for sid in self.chunkers:
            self._last_data[sid] = now

    def _check_channels(self):
        """A device that lists its channels (a file) must have every channel of the sensors file."""
        have = getattr(self.backend, "channels", None)
        if have is None:
            return
        for i, s in enumerate(self.cfg.sensors):
            for j, a in enumerate(s.axes):
                if a.channel not in have:
                    raise DeviceError(f"sensors[{i}].axes[{j}].channel",
                                      f"channel {a.channel!r} is not in {self.cfg.backend.get('path', 'the device')}; "
                                      f"its channels: {', '.join(have)}", self.cfg.path)

    def _state(self) -> dict:
        return {**self.backend.identity(), "resume_stamp_s": min(self._end.values())}

    def _resume(self):
        """Seek the backend to the saved position if the state file is for this very file."""
        try:
            saved = json.loads(self.state_path.read_text())
        except FileNotFoundError:
            return
        except (OSError, ValueError) as exc:
            self.state_note = f"state file {self.state_path} unreadable ({exc}); replay from the start"
            return
        ident = self.backend.identity()
        if not isinstance(saved, dict) or any(saved.get(k) != v for k, v in ident.items()):
            self.state_note = f"state file {self.state_path} is for another file or version; replay from the start"
            return
        t = saved.get("resume_stamp_s")
        if not isinstance(t, (int, float)) or isinstance(t, bool) or t != t or abs(t) == float("inf"):
            self.state_note = f"state file {self.state_path}: no valid resume_stamp_s; replay from the start"
            return
        self.backend.seek(float(t))
        self.resumed_at_s = float(t)
        for sid in self.chunkers:
            self._end[sid] = float(t)

    def save_state(self):
        """Write the replay position atomically (a temporary file renamed over the state file)."""
        if self.state_path is None or not self._end or not hasattr(self.backend, "identity"):
            return
        tmp = self.state_path.with_name(self.state_path.name + ".tmp")
        try:
            self.state_path.parent.mkdir(parents=True, exist_ok=True)
            with open(tmp, "w") as fh:
                json.dump(self._state(), fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.state_path)
        except OSError as exc:
            self.state_note = f"cannot write state file {self.state_path}: {exc}"
        self._saved_at = self.clock()

    def step(self, timeout_s: float = 0.05) -> list[Chunk]:
        """Finished chunks. The chunks of the previous call count as handed out (published) now."""
        if self.state_path is not None and (self._saved_at is None
                                            or self.clock() - self._saved_at >= self.state_period_s):
            self.save_state()
        out = []
        for blk in self.backend.poll(timeout_s):
            dest = self.route.get(blk.channel)
            if dest is None:
                self.unknown_channels[blk.channel] = self.unknown_channels.get(blk.channel, 0) + 1
                continue
            sid, axis = dest
            cal = self._cals.get(blk.channel)
            if cal is None or cal.fs_hz != blk.fs_hz:
                cal = self._cals[blk.channel] = ChannelCalibrator(self._cal_cfg[blk.channel], blk.fs_hz)
            v = cal(blk.values)
            out += self.chunkers[sid].push(axis, blk.t0_s, blk.fs_hz, v, clipped=cal.clipped(blk.values))
            self._last_data[sid] = self.clock()
        if self.backend.finished:
            for ch in self.chunkers.values():
                out += ch.flush()
        for c in out:
            self._end[c.sensor_id] = c.t0_s + c.samples.shape[1] / c.fs_hz
        return out

    def health(self) -> list[SensorHealth]:
        now = self.clock()
        out = []
        for sid, ch in self.chunkers.items():
            st = ch.stats
            elapsed = max(now - self._t_start, 1e-9)
            out.append(SensorHealth(sid, ch.fs_hz or 0.0, st.samples / elapsed, st.chunks, st.gaps,
                                    st.gap_samples, st.clipped_chunks, st.invalid_chunks,
                                    now - self._last_data[sid], st.rate_changes, st.late_samples_dropped))
        return out

    def stop(self):
        """Close the device; the replay position of everything handed out is saved."""
        self.save_state()
        self.backend.stop()
