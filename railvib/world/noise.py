"""The world's noise: ambient microtremor, road-traffic transients, sensor self-noise.

- **Microtremor** (ground velocity [m/s], every channel independent): white noise through a 2-pole
  Butterworth band-pass between ``corners_hz`` (the plateau of urban daytime cultural noise), scaled so
  that its r.m.s. within ``band_hz`` is ``rms_m_s``. Streaming: fixed segments, each from its own seeded
  Generator, through a filter whose state carries over (started in its steady state by a 30 s warm-up).
- **Road traffic** (ground velocity): bursts at Poisson times (``rate_per_hour``), each ``duration_s``
  long (uniform in the range) under a Hann envelope, band-limited noise in ``band_hz``, peak amplitude
  log-uniform in ``peak_m_s`` at ``reference_distance_m`` from a road parallel to the track at
  ``road_y_m``, falling as 1/distance to each receiver; horizontal axes 0.7 of the vertical, their own carrier.
- **Self-noise** (volts, after the geophone): white, ``self_noise_v_rms`` r.m.s.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import signal

from railvib.world.traffic import STREAM_MICROTREMOR, STREAM_ROAD, STREAM_SELF_NOISE, STREAM_WARMUP


def band_power_of_white(sos: np.ndarray, fs_hz: float, band_hz) -> float:
    """Power within band_hz of unit-variance white noise through ``sos`` (one-sided PSD 2/fs)."""
    f, h = signal.sosfreqz(sos, worN=1 << 16, fs=fs_hz)
    m = (f >= band_hz[0]) & (f <= band_hz[1])
    return float(np.trapezoid(np.abs(h[m]) ** 2, f[m]) * 2.0 / fs_hz)


class Microtremor:
    """Streaming microtremor of ``n_channels`` channels [m/s]."""

    def __init__(self, fs_hz: float, n_channels: int, rms_m_s: float, band_hz, corners_hz, seed: int,
                 stream: int = STREAM_MICROTREMOR):
        self.fs_hz, self.n, self.seed, self.stream = fs_hz, n_channels, seed, stream
        self.sos = signal.butter(2, list(corners_hz), btype="bandpass", fs=fs_hz, output="sos")
        p = band_power_of_white(self.sos, fs_hz, band_hz)
        self.scale = rms_m_s / math.sqrt(p) if p > 0 else 0.0
        self._zi = np.zeros((self.sos.shape[0], n_channels, 2))
        warm = np.random.default_rng([seed, STREAM_WARMUP, stream]).standard_normal((n_channels, int(30 * fs_hz)))
        _, self._zi = signal.sosfilt(self.sos, warm, axis=-1, zi=self._zi)

    def segment(self, k: int, n: int) -> np.ndarray:
        """Segment ``k`` (in order) of ``n`` samples [n_channels, n] [m/s]."""
        if self.scale == 0.0:
            return np.zeros((self.n, n))
        w = np.random.default_rng([self.seed, self.stream, k]).standard_normal((self.n, n))
        y, self._zi = signal.sosfilt(self.sos, w, axis=-1, zi=self._zi)
        return self.scale * y


def self_noise(seed: int, k: int, shape, rms_v: float) -> np.ndarray:
    """Self-noise [V] of segment ``k``."""
    if rms_v == 0.0:
        return np.zeros(shape)
    return rms_v * np.random.default_rng([seed, STREAM_SELF_NOISE, k]).standard_normal(shape)


@dataclasses.dataclass(frozen=True)
class RoadBurst:
    """A road vehicle: start time [s], duration [s], peak velocity at the reference distance [m/s]."""
    index: int
    t_start_s: float
    duration_s: float
    peak_m_s: float


def band_noise(rng: np.random.Generator, n: int, fs_hz: float, band_hz) -> np.ndarray:
    """Noise with a flat spectrum inside band_hz and nothing outside, unit r.m.s."""
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    spec = np.where((f >= band_hz[0]) & (f <= band_hz[1]), np.exp(2j * np.pi * rng.uniform(size=f.size)), 0.0)
    x = np.fft.irfft(spec, n)
    s = np.sqrt(np.mean(x * x))
    return x / s if s > 0 else x


class RoadTraffic:
    """Road-traffic bursts (lazily drawn, in time order) and their velocity at the receivers."""

    def __init__(self, cfg, seed: int, start_epoch_s: float, channels: list):
        self.cfg, self.seed = cfg, seed
        self.fs_hz = cfg.sample_rate_hz
        self._rng = np.random.default_rng([seed, STREAM_ROAD])
        self.epoch_s = start_epoch_s
        self._t = start_epoch_s
        self.bursts: list[RoadBurst] = []
        self._wave = {}
        recs = {r.id: r for r in cfg.receivers}
        self._gain = []
        for ch in channels:
            rid, axis = ch.split("/")
            d = max(abs(recs[rid].y_m - cfg.road_y_m), 1.0)
            self._gain.append((cfg.road_reference_distance_m / d) * (1.0 if axis == "z" else 0.7))
        self._gain = np.array(self._gain)
        self._axis_row = np.array(["xyz".index(ch.split("/")[1]) for ch in channels])
        self._draw_until(start_epoch_s)

    def _draw_until(self, t_s: float):
        cfg = self.cfg
        if cfg.road_rate_per_hour <= 0 or cfg.road_peak_m_s[1] <= 0:
            return
        while self._t <= t_s:
            self._t += float(self._rng.exponential(3600.0 / cfg.road_rate_per_hour))
            dur = float(self._rng.uniform(*cfg.road_duration_s))
            lo, hi = cfg.road_peak_m_s
            peak = float(math.exp(self._rng.uniform(math.log(max(lo, 1e-12)), math.log(hi))))
            self.bursts.append(RoadBurst(len(self.bursts), self._t, dur, peak))

    def _waveform(self, b: RoadBurst) -> np.ndarray:
        """[3, n] unit-peak waveforms (x, y, z carriers under the envelope)."""
        w = self._wave.get(b.index)
        if w is None:
            n = max(int(round(b.duration_s * self.fs_hz)), 4)
            rng = np.random.default_rng([self.seed, STREAM_ROAD, b.index])
            env = signal.windows.hann(n)
            w = np.array([env * band_noise(rng, n, self.fs_hz, self.cfg.road_band_hz) for _ in range(3)])
            w /= np.max(np.abs(w[2]))
            self._wave[b.index] = w
        return w

    def add(self, out: np.ndarray, i0: int):
        """Add the bursts overlapping samples [i0, i0 + n) of the world clock to ``out`` [n_channels, n] [m/s]."""
        n = out.shape[1]
        t0_s = self.epoch_s + i0 / self.fs_hz
        t1 = t0_s + n / self.fs_hz
        self._draw_until(t1)
        for b in self.bursts:
            if b.t_start_s >= t1 or b.t_start_s + b.duration_s + 1.0 / self.fs_hz <= t0_s:
                continue
            w = self._waveform(b)
            i_b = int(round((b.t_start_s - self.epoch_s) * self.fs_hz)) - i0  # burst start relative to out
            a, z = max(i_b, 0), min(i_b + w.shape[1], n)
            if z > a:
                out[:, a:z] += (b.peak_m_s * self._gain)[:, None] * w[self._axis_row, a - i_b:z - i_b]
        # forget bursts long past
        for b in [b for b in self.bursts if b.t_start_s + b.duration_s < t0_s]:
            self._wave.pop(b.index, None)
