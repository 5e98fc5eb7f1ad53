"""DIN 45672-2 (1995): evaluating a train passage in the railway working range.

An evaluation standard: it reduces one passage record to comparable numbers (measuring point to
measuring point, before and after a measure, train to train); the verdicts stay with DIN 4150-2/-3.
Formulas: shared/notes/standards.md.

- Meter: DIN 45669-1 in the railway working range 4–315 Hz (:func:`din45669_1.band_limit_sos`).
- Running r.m.s. v_F(t), τ = 0.125 s; level L_vF = 20 lg(v_F / V0_M_S), v_0 = 5·10⁻⁸ m/s (the older
  ISO 1683 reference; ISO 1683:2015 uses 1 nm/s, 34 dB apart: every output names it).
- Stretches: T3 the whole event (the record given), T2 the passage (from where v_F first reaches a
  quarter of its maximum to where it last falls below it), T1 ≈ 4 s centred on the maximum of v_F
  (inside T2; T1 = T2 for a passage shorter than 4 s).
- Interval r.m.s. over a stretch (Formula 4); event value v_E = ṽ_3 · sqrt(T3 / 3600 s): the constant
  velocity that over one hour carries the passage's energy, L_vE its level.
- Third-octave levels 4–315 Hz (interval over T1, and the maximum of each band's running r.m.s.);
  narrow band: one-sided PSD, Hann window, 50 % overlap, 1.25 Hz lines, added back into third
  octaves with the line counts of Table 1 (:data:`LINE_COUNTS`).
- Passages of one class are averaged energetically (:func:`energy_average`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from railvib.signal.designed import designed_once
from railvib.standards import din4150_2, din45669_1

V0_M_S = 5e-8            #: reference velocity of the levels [m/s] (ISO 1683 before 2015)
V0_NAME = "re 5e-8 m/s"  #: how every output names the reference
T1_S = 4.0               #: length of stretch T1 [s]
T2_FRACTION = 0.25       #: T2 starts and ends where v_F crosses this fraction of its maximum [-]
HOUR_S = 3600.0          #: the event value refers the passage's energy to one hour [s]
PSD_RESOLUTION_HZ = 1.25  #: line spacing of the narrow-band spectrum [Hz]
#: Third-octave bands of the railway working range: nominal centre [Hz] → exact base-10 centre.
THIRD_OCTAVES_HZ = {nom: 10 ** (n / 10) for nom, n in zip(
    (4, 5, 6.3, 8, 10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80, 100, 125, 160, 200, 250, 315), range(6, 26))}
#: Table 1: narrow-band (1.25 Hz) lines added into each third-octave band.
LINE_COUNTS = {4: 1, 5: 1, 6.3: 1, 8: 2, 10: 2, 12.5: 2, 16: 3, 20: 3, 25: 5, 31.5: 6, 40: 7, 50: 9,
               63: 12, 80: 14, 100: 18, 125: 23, 160: 29, 200: 37, 250: 46, 315: 58}


def level_db(v_m_s):
    """Velocity level 20 lg(v / 5e-8 m/s) [dB]; −inf for 0."""
    v = np.asarray(v_m_s, dtype=float)
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(v / V0_M_S)


def running_rms(v_m_s, fs_hz: float, tau_s: float = din4150_2.TAU_S) -> np.ndarray:
    """v_F(t): exponential running r.m.s. with time constant ``tau_s`` [m/s], one value per sample."""
    a = math.exp(-1.0 / (fs_hz * tau_s))
    v = np.asarray(v_m_s, dtype=float)
    return np.sqrt(signal.lfilter([1.0 - a], [1.0, -a], v * v, axis=-1))


def band_limited(v_m_s, fs_hz: float, working_range: str = "railway") -> np.ndarray:
    """The velocity through the DIN 45669-1 band limitation of ``working_range`` [m/s]."""
    return signal.sosfilt(din45669_1.band_limit_sos(fs_hz, working_range), np.asarray(v_m_s, dtype=float))


@dataclass(frozen=True)
class Stretches:
    """Sample index ranges [start, stop) of T1, T2 and T3."""
    t1: tuple
    t2: tuple
    t3: tuple

    def seconds(self, fs_hz: float) -> dict:
        return {k: (b - a) / fs_hz for k, (a, b) in (("t1", self.t1), ("t2", self.t2), ("t3", self.t3))}


def stretches(v_f, fs_hz: float, t1_s: float = T1_S, fraction: float = T2_FRACTION) -> Stretches:
    """T1, T2, T3 of a record from its running r.m.s. ``v_f`` [m/s] (see the module docstring)."""
    v_f = np.asarray(v_f, dtype=float)
    n = v_f.size
    if n == 0 or not np.isfinite(v_f).all():
        raise ValueError("running r.m.s.: expected a non-empty finite record")
    i_max = int(np.argmax(v_f))
    above = np.flatnonzero(v_f >= fraction * v_f[i_max])
    t2 = (int(above[0]), int(above[-1]) + 1)
    n1 = int(round(t1_s * fs_hz))
    if n1 >= t2[1] - t2[0]:
        t1 = t2
    else:
        start = min(max(i_max - n1 // 2, t2[0]), t2[1] - n1)
        t1 = (start, start + n1)
    return Stretches(t1, t2, (0, n))


def interval_rms(v_m_s, span) -> float:
    """Interval r.m.s. over ``span`` = (start, stop) samples (Formula 4) [m/s]."""
    seg = np.asarray(v_m_s, dtype=float)[span[0]:span[1]]
    return float(np.sqrt(np.mean(seg * seg))) if seg.size else math.nan


def event_value(rms_t3_m_s: float, t3_s: float) -> float:
    """v_E = ṽ_3 · sqrt(T3 / 1 h) [m/s]; event values of an hour's passages add in square."""
    return rms_t3_m_s * math.sqrt(t3_s / HOUR_S)


@designed_once
def third_octave_sos(f_centre_hz: float, fs_hz: float) -> np.ndarray:
    """Third-octave band-pass (3-pole-pair Butterworth between the base-10 band edges f·10^(∓1/20))."""
    lo, hi = f_centre_hz * 10 ** (-1 / 20), f_centre_hz * 10 ** (1 / 20)
    if hi >= 0.5 * fs_hz:
        raise ValueError(f"third octave {f_centre_hz:.3g} Hz: upper edge {hi:.4g} Hz is not below half the "
                         f"sample rate ({0.5 * fs_hz:g} Hz)")
    return signal.butter(3, [lo, hi], "bandpass", fs=fs_hz, output="sos")


def third_octave_bands(fs_hz: float) -> dict:
    """The bands of :data:`THIRD_OCTAVES_HZ` evaluated at ``fs_hz``: nominal → exact centre [Hz]
    (those whose upper edge is below 0.45·fs)."""
    return {nom: fc for nom, fc in THIRD_OCTAVES_HZ.items() if fc * 10 ** (1 / 20) < 0.45 * fs_hz}


def third_octave_levels_many(v_m_s, fs_hz: float, spans) -> list[tuple[dict, dict]]:
    """:func:`third_octave_levels` of every row of v [n_channels, n] [m/s], each over its own span,
    in one pass of the filter bank (:func:`railvib.signal.filterbank.band_mean_squares`)."""
    from railvib.signal.filterbank import band_mean_squares
    bands = third_octave_bands(fs_hz)
    sos = np.array([third_octave_sos(fc, fs_hz) for fc in bands.values()]).reshape(len(bands), -1, 6)
    a = math.exp(-1.0 / (fs_hz * din4150_2.TAU_S))
    interval, maximum = band_mean_squares(v_m_s, sos, a, spans)
    li, lm = level_db(np.sqrt(interval)), level_db(np.sqrt(maximum))
    return [({nom: float(li[b, c]) for b, nom in enumerate(bands)}, {nom: float(lm[b, c]) for b, nom in enumerate(bands)})
            for c in range(interval.shape[1])]


def third_octave_levels(v_m_s, fs_hz: float, span) -> tuple[dict, dict]:
    """Per band (nominal centre [Hz]): level of the interval r.m.s. over ``span`` and of the maximum
    running r.m.s. (τ = 0.125 s) [dB re 5e-8 m/s]. Bands above 0.45·fs are left out."""
    return third_octave_levels_many(np.asarray(v_m_s, dtype=float)[None, :], fs_hz, [span])[0]


def narrowband_psd(v_m_s, fs_hz: float, span=None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD [(m/s)²/Hz] at 1.25 Hz lines: Hann window, 50 % overlap (Welch)."""
    v = np.asarray(v_m_s, dtype=float)
    if span is not None:
        v = v[span[0]:span[1]]
    nper = int(round(fs_hz / PSD_RESOLUTION_HZ))
    if v.size < nper:
        raise ValueError(f"{v.size / fs_hz:.2f} s of data: the 1.25 Hz spectrum needs at least "
                         f"{nper / fs_hz:.2f} s")
    return signal.welch(v, fs_hz, window="hann", nperseg=nper, noverlap=nper // 2, scaling="density")


def third_octaves_from_psd(f_hz, psd) -> dict:
    """Band levels [dB re 5e-8 m/s] from narrow-band lines: for each band the LINE_COUNTS lines
    nearest its centre, Σ PSD · Δf."""
    f_hz, psd = np.asarray(f_hz), np.asarray(psd)
    df = float(f_hz[1] - f_hz[0])
    out = {}
    for nom, fc in THIRD_OCTAVES_HZ.items():
        k = LINE_COUNTS[nom]
        idx = np.argsort(np.abs(f_hz - fc), kind="stable")[:k]
        if f_hz[idx].max() >= f_hz[-1]:
            continue
        out[nom] = float(level_db(math.sqrt(float(np.sum(psd[idx])) * df)))
    return out


def energy_average(values) -> float:
    """Energetic average of r.m.s. values of several passages: sqrt(mean(x²))."""
    x = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def level_energy_average(levels_db) -> float:
    """Energetic average of levels: 10 lg(mean(10^(L/10))) [dB]."""
    x = np.asarray(levels_db, dtype=float)
    return float(10 * np.log10(np.mean(10 ** (x / 10)))) if x.size else math.nan


@dataclass
class PassageEvaluation:
    """DIN 45672-2 values of one passage record (velocities in m/s, levels in dB re 5e-8 m/s)."""
    fs_hz: float
    working_range: str
    t1_s: float
    t2_s: float
    t3_s: float
    t1_start_s: float
    rms_t1_m_s: float
    rms_t2_m_s: float
    rms_t3_m_s: float
    v_fmax_m_s: float
    v_e_m_s: float
    l_vfmax_db: float
    l_ve_db: float
    third_octave_interval_db: dict = field(default_factory=dict)
    third_octave_max_db: dict = field(default_factory=dict)
    reference: str = V0_NAME


def evaluate_passage(v_m_s, fs_hz: float, working_range: str = "railway") -> PassageEvaluation:
    """Everything DIN 45672-2 reduces one axis of a passage record [m/s] to."""
    v = np.asarray(v_m_s, dtype=float)
    if v.ndim != 1 or v.size == 0 or not np.isfinite(v).all():
        raise ValueError("passage record: expected one finite, non-empty axis of velocities [m/s]")
    return evaluate_passages(v[None, :], fs_hz, working_range)[0]


def evaluate_passages(v_m_s, fs_hz: float, working_range: str = "railway") -> list[PassageEvaluation]:
    """:func:`evaluate_passage` of every axis (row) of one passage record v [n_axes, n] [m/s], the
    third octaves of all axes in one pass."""
    v = np.asarray(v_m_s, dtype=float)
    if v.ndim != 2 or v.size == 0 or not np.isfinite(v).all():
        raise ValueError("passage record: expected finite, non-empty axes of velocities [m/s] [n_axes, n]")
    y = band_limited(v, fs_hz, working_range)       # along each row
    v_f = running_rms(y, fs_hz)
    sts = [stretches(row, fs_hz) for row in v_f]
    bands = third_octave_levels_many(y, fs_hz, [st.t1 for st in sts])
    out = []
    for yi, vfi, st, (interval, maximum) in zip(y, v_f, sts, bands):
        secs = st.seconds(fs_hz)
        r3 = interval_rms(yi, st.t3)
        v_e = event_value(r3, secs["t3"])
        out.append(PassageEvaluation(
            fs_hz=fs_hz, working_range=working_range, t1_s=secs["t1"], t2_s=secs["t2"], t3_s=secs["t3"],
            t1_start_s=st.t1[0] / fs_hz, rms_t1_m_s=interval_rms(yi, st.t1), rms_t2_m_s=interval_rms(yi, st.t2),
            rms_t3_m_s=r3, v_fmax_m_s=float(vfi.max()), v_e_m_s=v_e, l_vfmax_db=float(level_db(vfi.max())),
            l_ve_db=float(level_db(v_e)), third_octave_interval_db=interval, third_octave_max_db=maximum))
    return out
