"""The world's instrument chain: ground velocity → geophone → volts → ADC counts.

- Geophone (moving coil): H(s) = s² / (s² + 2ζω₀s + ω₀²) times the sensitivity S [V/(m/s)]; at f₀ the
  gain is 1/(2ζ) of the high-frequency sensitivity with a 90° phase lead. Applied in the time domain
  by the bilinear transform pre-warped at f₀ (exact there), with carried state so that block
  boundaries do not matter.
- ADC: a b-bit converter over ±full scale: code = round(V / LSB), LSB = full scale / 2^(b−1), clipped
  to [−2^(b−1), 2^(b−1) − 1] (a signal beyond full scale reads as full scale).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import signal


def geophone_response(f, natural_frequency_hz: float = 4.5, damping: float = 0.7) -> np.ndarray:
    """Analogue response H(iω) = −u² / (1 − u² + 2iζu), u = f/f₀ [-] (s²/(s² + 2ζω₀s + ω₀²) at s = iω;
    → 1 well above f₀, i/(2ζ) at f₀); times S gives V/(m/s)."""
    u = np.asarray(f, dtype=float) / natural_frequency_hz
    return -(u * u) / (1 - u * u + 2j * damping * u)


class Geophone:
    """Streaming geophone of one or more channels: velocity [m/s] → output voltage [V]."""

    def __init__(self, fs_hz: float, n_channels: int, natural_frequency_hz: float = 4.5, damping: float = 0.7,
                 sensitivity_v_per_m_s: float = 28.8):
        self.fs_hz, self.f0, self.zeta, self.sensitivity = fs_hz, natural_frequency_hz, damping, sensitivity_v_per_m_s
        w0 = 2 * math.pi * natural_frequency_hz
        k = w0 / math.tan(w0 / (2 * fs_hz))   # pre-warped at f0
        bz, az = signal.bilinear([1.0, 0.0, 0.0], [1.0, 2 * damping * w0, w0 * w0], fs=k / 2)
        self.sos = signal.tf2sos(bz, az)
        self._zi = np.zeros((self.sos.shape[0], n_channels, 2))

    def response(self, f) -> np.ndarray:
        """Analogue response including the sensitivity [V/(m/s)]."""
        return self.sensitivity * geophone_response(f, self.f0, self.zeta)

    def __call__(self, v_m_s: np.ndarray) -> np.ndarray:
        """Filter [n_channels, n] velocities; returns volts, state carried to the next call."""
        y, self._zi = signal.sosfilt(self.sos, np.asarray(v_m_s, dtype=float), axis=-1, zi=self._zi)
        return self.sensitivity * y


class Adc:
    """b-bit ADC over ±full_scale_v: volts → integer codes (as float64)."""

    def __init__(self, bits: int = 24, full_scale_v: float = 2.5):
        self.bits, self.full_scale_v = bits, full_scale_v
        self.lsb_v = full_scale_v / 2 ** (bits - 1)
        self.code_min, self.code_max = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1

    def __call__(self, volts) -> np.ndarray:
        return np.clip(np.round(np.asarray(volts, dtype=float) / self.lsb_v), self.code_min, self.code_max)

    def clipped(self, codes) -> np.ndarray:
        c = np.asarray(codes)
        return (c >= self.code_max) | (c <= self.code_min)
