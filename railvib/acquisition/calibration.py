"""Per-channel calibration: raw device values → velocity [m/s].

Chains (each a small IIR filter with carried state, so chunking does not matter):

- ``velocity``: values already in m/s or mm/s (recorded files).
- ``geophone``: counts × volts_per_count [V] / sensitivity [V/(m/s)]; optionally the response of
  the moving coil, H(s) = s² / (s² + 2ζω₀s + ω₀²) (natural frequency f₀, damping ζ), is
  replaced by that of a geophone with a lower corner f₁ (default 1 Hz, ζ₁ = 0.707):
  H_corr(s) = (s² + 2ζω₀s + ω₀²) / (s² + 2ζ₁ω₁s + ω₁²) — flat above both corners, stable, and it
  boosts 1–4.5 Hz by at most (f₀/f₁)² instead of without bound.
- ``accelerometer``: counts × volts_per_count / (sensitivity [V/g] / g) → m/s², then
  ``acceleration`` below.
- ``acceleration``: values in m/s² (or g), integrated to velocity by
  H(s) = s / (s² + √2 ω_c s + ω_c²) = (1/s) · Butterworth 2-pole high-pass at f_c
  (default 0.5 Hz), which removes offset and drift that a plain integrator would accumulate.

Analogue sections are mapped with the bilinear transform pre-warped at their corner
(:func:`railvib.standards.din45669_1.prewarped_bilinear`, the project's one design).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from railvib.standards.din45669_1 import prewarped_bilinear

G_M_S2 = 9.80665  #: standard gravity [m/s²]

KINDS = ("velocity", "geophone", "accelerometer", "acceleration")


@dataclass(frozen=True)
class Calibration:
    """How one channel's raw values become velocity [m/s]."""
    input: str = "velocity"                 # one of KINDS
    unit: str = "m/s"                       # velocity: m/s | mm/s; acceleration: m/s^2 | g
    volts_per_count: float = 1.0            # geophone / accelerometer [V/count]
    sensitivity: float = 28.8               # geophone [V/(m/s)] or accelerometer [V/g]
    natural_frequency_hz: float = 4.5       # geophone f₀ [Hz]
    damping: float = 0.56                   # geophone ζ (open circuit) [-]
    correct_response: bool = False          # geophone: extend the response down to corrected_corner_hz
    corrected_corner_hz: float = 1.0        # [Hz]
    integration_highpass_hz: float = 0.5    # acceleration → velocity high-pass [Hz]
    full_scale_counts: float | None = None  # |raw| at or above this is clipped (None: never)

    def scale(self) -> float:
        """Factor from raw values to the chain's SI input (m/s or m/s²)."""
        if self.input == "velocity":
            return {"m/s": 1.0, "mm/s": 1e-3}[self.unit]
        if self.input == "geophone":
            return self.volts_per_count / self.sensitivity
        if self.input == "accelerometer":
            return self.volts_per_count / self.sensitivity * G_M_S2
        return {"m/s^2": 1.0, "g": G_M_S2}[self.unit]

    def sos(self, fs_hz: float) -> np.ndarray:
        """Second-order sections after the scale (empty: none)."""
        if self.input == "geophone" and self.correct_response:
            w0, w1 = 2 * math.pi * self.natural_frequency_hz, 2 * math.pi * self.corrected_corner_hz
            b = [1.0, 2 * self.damping * w0, w0 * w0]
            a = [1.0, 2 * 0.70710678 * w1, w1 * w1]
            return prewarped_bilinear(b, a, fs_hz, self.natural_frequency_hz)
        if self.input in ("accelerometer", "acceleration"):
            wc = 2 * math.pi * self.integration_highpass_hz
            return prewarped_bilinear([1.0, 0.0], [1.0, math.sqrt(2) * wc, wc * wc], fs_hz,
                                      self.integration_highpass_hz)
        return np.zeros((0, 6))


class ChannelCalibrator:
    """Streaming application of a Calibration at one sample rate."""

    def __init__(self, cal: Calibration, fs_hz: float):
        self.cal, self.fs_hz = cal, fs_hz
        self._k = cal.scale()
        self._sos = cal.sos(fs_hz)
        self._zi = None

    def __call__(self, raw) -> np.ndarray:
        x = np.asarray(raw, dtype=np.float64) * self._k
        if self._sos.shape[0] and x.size:
            if self._zi is None:
                # start in the steady state of the first block's mean: an offset (a tilted accelerometer,
                # a DC-coupled geophone) gives no start-up transient that would read as a PPV
                self._zi = signal.sosfilt_zi(self._sos) * float(np.mean(x))
            x, self._zi = signal.sosfilt(self._sos, x, zi=self._zi)
        return x

    def clipped(self, raw) -> bool:
        fs = self.cal.full_scale_counts
        return fs is not None and bool(np.any(np.abs(np.asarray(raw)) >= fs))
