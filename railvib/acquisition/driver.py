"""The device-independent part of the sensor driver: backend → calibration → chunks, plus the
health figures (/diagnostics) per sensor. No ROS here; ``nodes/sensor_driver.py`` publishes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from railvib.acquisition.calibration import ChannelCalibrator
from railvib.acquisition.chunker import Chunk, Chunker
from railvib.acquisition.config import DeviceConfig, make_backend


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

    def __init__(self, cfg: DeviceConfig, backend=None, clock=time.monotonic):
        self.cfg = cfg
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
        self.backend.start()
        now = self.clock()
        self._t_start = now
        for sid in self.chunkers:
            self._last_data[sid] = now

    def step(self, timeout_s: float = 0.05) -> list[Chunk]:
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
        self.backend.stop()
