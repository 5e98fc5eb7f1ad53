"""DIN 45669-1 measuring chain for DIN 4150-2: band limitation 1–80 Hz and the KB weighting.

Analogue definition (standards.md; seed 000 eq. 10):

- band limitation for buildings, f_u = 1 Hz, f_o = 80 Hz:
  2-pole Butterworth high-pass at 0.8·f_u = 0.8 Hz, 2-pole Butterworth low-pass at f_o/0.8 = 100 Hz;
- KB weighting: H_KB(f) = 1 / (1 − j·f_0/f), f_0 = 5.6 Hz, i.e. the first-order high-pass s/(s + ω_0).

Overall |H(f)| = 1 / sqrt[(1 + (0.8 f_u/f)^4)(1 + (0.8 f/f_o)^4)(1 + (f_0/f)^2)].

Digital design: each analogue section is mapped by the bilinear transform pre-warped at the
section's own corner frequency, so each corner is exact. For fs >= 1 kHz the digital magnitude
stays within 1 % of the analogue one up to 100 Hz (test_din45669_digital_matches_analogue). The
low-pass corner cannot be pre-warped at or above 0.45·fs; for 200 Hz <= fs < 222 Hz it is matched
at 0.45·fs instead, and :func:`max_deviation` reports the resulting error.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from railvib.signal.designed import designed_once

F_U_HZ = 1.0               #: lower limit of the building working range [Hz]
F_O_HZ = 80.0              #: upper limit of the building working range [Hz]
HIGHPASS_HZ = 0.8 * F_U_HZ  #: 2-pole Butterworth high-pass corner [Hz]
LOWPASS_HZ = F_O_HZ / 0.8   #: 2-pole Butterworth low-pass corner [Hz]
KB_CORNER_HZ = 5.6          #: corner of the KB weighting's high-pass pole [Hz]
MIN_SAMPLE_RATE_HZ = 200.0  #: lowest sample rate railvib evaluates [Hz]


def analogue_response(f_hz, *, band_limit: bool = True, kb: bool = True) -> np.ndarray:
    """Complex analogue response of the chain at frequencies ``f_hz`` [Hz] (dimensionless)."""
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    h = np.ones_like(s)
    if band_limit:
        for btype, fc in (("highpass", HIGHPASS_HZ), ("lowpass", LOWPASS_HZ)):
            b, a = signal.butter(2, 2 * np.pi * fc, btype, analog=True)
            h = h * np.polyval(b, s) / np.polyval(a, s)
    if kb:
        w0 = 2 * np.pi * KB_CORNER_HZ
        h = h * s / (s + w0)
    return h


def prewarped_bilinear(b, a, fs_hz: float, f_match_hz: float) -> np.ndarray:
    """Bilinear map of analogue (b, a) [s in rad/s] exact at ``f_match_hz`` [Hz], as second-order
    sections at ``fs_hz`` [Hz]: the one digital design of every analogue section in railvib (this
    chain, the PPV high-pass, the calibration chains)."""
    # s = K (z - 1)/(z + 1) with K = ω_m / tan(ω_m / (2 fs)); scipy's bilinear uses K = 2 fs_eff.
    w_m = 2 * np.pi * f_match_hz
    k = w_m / np.tan(w_m / (2 * fs_hz))
    bz, az = signal.bilinear(b, a, fs=k / 2)
    return signal.tf2sos(bz, az)


@designed_once
def butterworth_highpass_sos(f_c_hz: float, fs_hz: float) -> np.ndarray:
    """2-pole Butterworth high-pass at ``f_c_hz`` [Hz], pre-warped at its corner (exact -3 dB there)."""
    if not (np.isfinite(f_c_hz) and 0 < f_c_hz < 0.5 * fs_hz):
        raise ValueError(f"high-pass corner {f_c_hz} Hz: expected above 0 and below half the sample rate "
                         f"({0.5 * fs_hz:g} Hz)")
    b, a = signal.butter(2, 2 * np.pi * f_c_hz, "highpass", analog=True)
    return prewarped_bilinear(b, a, fs_hz, f_c_hz)


#: Working ranges (f_u, f_o) [Hz]: buildings (DIN 4150-2) and railways (DIN 45672-2).
WORKING_RANGES_HZ = {"building": (F_U_HZ, F_O_HZ), "railway": (4.0, 315.0)}


@designed_once
def band_limit_sos(fs_hz: float, working_range: str = "building") -> np.ndarray:
    """Band limitation of a working range: 2-pole Butterworth high-pass at 0.8·f_u and low-pass at
    f_o/0.8, each pre-warped at its corner [sections at ``fs_hz``]. The railway range (4–315 Hz)
    needs fs above 2·f_o/0.8/0.45 ≈ 1750 Hz for its low-pass corner to be exact."""
    if working_range not in WORKING_RANGES_HZ:
        raise ValueError(f"working range {working_range!r}: expected {' or '.join(WORKING_RANGES_HZ)}")
    f_u, f_o = WORKING_RANGES_HZ[working_range]
    f_lp = f_o / 0.8
    if not np.isfinite(fs_hz) or fs_hz < 2.0 * f_o:
        raise ValueError(f"sample rate {fs_hz} Hz: expected at least {2 * f_o:g} Hz for the "
                         f"{f_u:g}–{f_o:g} Hz {working_range} working range of DIN 45669-1")
    b, a = signal.butter(2, 2 * np.pi * f_lp, "lowpass", analog=True)
    return np.vstack([butterworth_highpass_sos(0.8 * f_u, fs_hz),
                      prewarped_bilinear(b, a, fs_hz, min(f_lp, 0.45 * fs_hz))])


#: Below 200 Hz (a Raspberry Shake: 100 Hz) KB can only be indicative: the band ends below Nyquist.
INDICATIVE_NOTE = "indicative (fs < 200 Hz)"
INDICATIVE_LOWPASS_FRACTION = 0.4   #: low-pass corner of the indicative chain, × fs [-]
MIN_INDICATIVE_RATE_HZ = 50.0       #: below this not even an indicative KB is given [Hz]


@designed_once
def indicative_weighting_sos(fs_hz: float) -> np.ndarray:
    """KB chain for 50 Hz <= fs < 200 Hz: as :func:`weighting_sos` but with the 100 Hz low-pass moved
    to 0.4·fs (40 Hz at 100 Hz), so the band is 1 Hz to 0.4·fs instead of 1–80 Hz. Results from it
    are marked :data:`INDICATIVE_NOTE`: below the low-pass corner they follow the standard's chain,
    above it they are attenuated."""
    if not np.isfinite(fs_hz) or not MIN_INDICATIVE_RATE_HZ <= fs_hz < MIN_SAMPLE_RATE_HZ:
        raise ValueError(f"sample rate {fs_hz} Hz: the indicative KB chain is for "
                         f"{MIN_INDICATIVE_RATE_HZ:g}–{MIN_SAMPLE_RATE_HZ:g} Hz")
    f_lp = INDICATIVE_LOWPASS_FRACTION * fs_hz
    b, a = signal.butter(2, 2 * np.pi * f_lp, "lowpass", analog=True)
    w0 = 2 * np.pi * KB_CORNER_HZ
    return np.vstack([butterworth_highpass_sos(HIGHPASS_HZ, fs_hz), prewarped_bilinear(b, a, fs_hz, f_lp),
                      prewarped_bilinear([1.0, 0.0], [1.0, w0], fs_hz, KB_CORNER_HZ)])


@designed_once
def weighting_sos(fs_hz: float, *, band_limit: bool = True, kb: bool = True) -> np.ndarray:
    """Second-order sections of the digital chain at sample rate ``fs_hz`` [Hz].

    Filter the velocity in mm/s with these to get KB(t) (dimensionless, per 1 mm/s).
    """
    if not np.isfinite(fs_hz) or fs_hz < MIN_SAMPLE_RATE_HZ:
        raise ValueError(f"sample rate {fs_hz} Hz: expected at least {MIN_SAMPLE_RATE_HZ:g} Hz "
                         "for the 1–80 Hz band of DIN 45669-1")
    sections = []
    if band_limit:
        sections.append(butterworth_highpass_sos(HIGHPASS_HZ, fs_hz))
        b, a = signal.butter(2, 2 * np.pi * LOWPASS_HZ, "lowpass", analog=True)
        sections.append(prewarped_bilinear(b, a, fs_hz, min(LOWPASS_HZ, 0.45 * fs_hz)))
    if kb:
        w0 = 2 * np.pi * KB_CORNER_HZ
        sections.append(prewarped_bilinear([1.0, 0.0], [1.0, w0], fs_hz, KB_CORNER_HZ))
    return np.vstack(sections)


def max_deviation(fs_hz: float, f_max_hz: float = LOWPASS_HZ, f_min_hz: float = 1.0) -> float:
    """Largest relative magnitude error |H_digital|/|H_analogue| − 1 between f_min and f_max [-]."""
    f = np.geomspace(f_min_hz, min(f_max_hz, 0.499 * fs_hz), 2000)
    _, hd = signal.sosfreqz(weighting_sos(fs_hz), worN=f, fs=fs_hz)
    return float(np.max(np.abs(np.abs(hd) / np.abs(analogue_response(f)) - 1.0)))
