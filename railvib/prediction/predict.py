"""Predicted receiver velocity of a passage: v(t) = IDFT(M(f) · DFT(F_dyn(t))) (seed 001 eq. 5–6).

The one prediction pipeline, used by the ``simulator`` node and ``railvib predict``:
:func:`force_record` (a PassageResult → its forces, resampled anti-aliased by
railvib.signal.resample) → :func:`predict_passage` (F_dyn → the velocity at every receiver).
The same forces give the same velocities bit for bit; ``railvib simulate --out`` writes the
forces exactly (:func:`write_forces_csv`) and ``railvib predict`` reads them back
(:func:`read_forces_csv`).

F_dyn is the dynamic part of the wheel/rail force at the defect, summed over every wheel/rail
contact of both rails: contacts_per_row · Σ_wheelsets (F_w(t) − F_w,static) (PassageResult
.total_dynamic_force_n: a drop-weight mobility is per unit force on one rail head, and a defect
on both rails loads both); the quasi-static load moves with the vehicle and is neglected
(seed 001 §4). The mobility is interpolated (real and imaginary parts) onto the DFT grid and
band-limited to ``band_hz`` (default: the band where the coherence is good), and never beyond
the force's pass band (resample.PASS_FRACTION · fs: 0.8 × its Nyquist), with cosine tapers of
``taper_hz``; the record is zero-padded by the mobility's window so that the circular
convolution cannot wrap the response of the last impacts onto the first.
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sfft

from railvib.prediction.mobility import Mobility
from railvib.signal.resample import PASS_FRACTION, check_rate, resample

#: contacts per row assumed for a forces CSV without a ``contacts_per_row`` column: one wheel
#: on one rail of railvib's symmetric half-vehicle, the same force on the other rail
DEFAULT_CONTACTS_PER_ROW = 2
STATIC_SUFFIX = "_static_n"
CONTACTS_COLUMN = "contacts_per_row"


@dataclass
class ForceRecord:
    """Wheel/rail forces of a passage on a regular grid (SI units).

    time_s [s] (n,); force_n [N] (n_rows, n), compression positive, each row the force of one
    wheel on one rail; fs_hz [Hz]; static_n [N] (n_rows,) the static load of each row;
    contacts_per_row: wheel/rail contacts each row stands for (2: both rails); names per row.
    """
    time_s: np.ndarray
    force_n: np.ndarray
    fs_hz: float
    static_n: np.ndarray
    contacts_per_row: int = DEFAULT_CONTACTS_PER_ROW
    names: list = field(default_factory=list)
    rails: list = field(default_factory=list)   # per row: "both" (the half vehicle), "left", "right"

    def __post_init__(self):
        if not self.rails:
            self.rails = [_rail_of(n) for n in self.names] if self.names else ["both"] * self.force_n.shape[0]

    def total_dynamic_force_n(self) -> np.ndarray:
        """Σ over every wheel/rail contact of F − F_static [N], shape (n,)."""
        return self.contacts_per_row * (self.force_n - self.static_n.reshape(-1, 1)).sum(axis=0)

    def rail_dynamic_force_n(self, rail: str) -> np.ndarray:
        """Σ over the contacts on one rail ("left" | "right") of F − F_static [N], shape (n,):
        a "both" row (the half vehicle) is on each rail once."""
        dyn = self.force_n - self.static_n.reshape(-1, 1)
        rows = [i for i, r in enumerate(self.rails) if r in (rail, "both")]
        return dyn[rows].sum(axis=0) if rows else np.zeros(self.force_n.shape[1])


def _rail_of(name: str) -> str:
    return "left" if name.endswith("_left") else "right" if name.endswith("_right") else "both"


def _row_names(res) -> list:
    """One unique name per force row: the wheelset's, with _left/_right on a two-rail passage."""
    rails = list(getattr(res, "rails", []) or [])
    if not rails or all(r == "both" for r in rails):
        return list(res.wheelset_names)
    return [f"{n}_{r}" for n, r in zip(res.wheelset_names, rails)]


def force_record(forces, fs_out=None) -> ForceRecord:
    """The forces of a PassageResult (or a ForceRecord) as a ForceRecord at fs_out [Hz]
    (None: as they are), resampled by railvib.signal.resample (anti-aliased, exact rate)."""
    if isinstance(forces, ForceRecord):
        rec = forces
    else:  # a railvib.physics PassageResult
        rec = ForceRecord(np.asarray(forces.time_s, dtype=float), np.asarray(forces.force_n, dtype=float),
                          float(forces.sample_rate_hz), np.asarray(forces.static_wheel_load_n, dtype=float),
                          int(forces.contacts_per_row), _row_names(forces),
                          list(getattr(forces, "rails", []) or []))
    if fs_out is None:
        return rec
    fs_out = check_rate(fs_out, "output sample rate")
    if fs_out == rec.fs_hz:
        return rec
    t, f = resample(rec.force_n, rec.fs_hz, fs_out, float(rec.time_s[0]))
    return ForceRecord(t, f, fs_out, rec.static_n.copy(), rec.contacts_per_row, list(rec.names), list(rec.rails))


def _taper(f, lo, hi, width):
    w = np.ones_like(f)
    w[f < lo - width] = 0.0
    w[f > hi + width] = 0.0
    rise = (f >= lo - width) & (f < lo)
    w[rise] = 0.5 * (1 - np.cos(np.pi * (f[rise] - (lo - width)) / width))
    fall = (f > hi) & (f <= hi + width)
    w[fall] = 0.5 * (1 + np.cos(np.pi * (f[fall] - hi) / width))
    return w


def prediction_band_hz(mob: Mobility, receiver: int, fs_hz: float, band_hz=None,
                       taper_hz: float = 2.0) -> tuple[float, float]:
    """(f_lo, f_hi) [Hz] the prediction of ``receiver`` uses: band_hz or the coherent band, cut to
    the mobility's range and to the force's pass band (PASS_FRACTION · fs_hz, taper included)."""
    lo, hi = band_hz if band_hz is not None else mob.valid_band_hz(receiver)
    if not np.isfinite(lo):
        raise ValueError(f"receiver {mob.receivers[receiver]}: no trusted band (coherence >= {mob.coherence_min} "
                         "and the drop's force spectrum within its drop limit)")
    hi = min(hi, mob.frequency_hz[-1], PASS_FRACTION * fs_hz - taper_hz)
    if not hi > lo:
        raise ValueError(f"receiver {mob.receivers[receiver]}: its band starts at {lo:g} Hz, above the forces' "
                         f"pass band (up to {PASS_FRACTION * fs_hz:g} Hz at {fs_hz:g} Hz): use a higher sample rate")
    return float(lo), float(hi)


def predict_velocity(mob: Mobility, force_n, fs_hz: float, static_n=None, band_hz=None,
                     taper_hz: float = 2.0) -> np.ndarray:
    """Velocity [m/s] at every receiver of ``mob``, shape [n_receivers, n], at the force's rate.

    force_n [n_rows, n] or [n] [N]: forces on the rail, summed as given (for a passage use
    :func:`predict_passage`, which counts both rails); static_n: the static load per row [N]
    (default: the first sample of each row); band_hz: (f_lo, f_hi) [Hz] or None for the coherent
    band (see :func:`prediction_band_hz`).
    """
    F = np.atleast_2d(np.asarray(force_n, dtype=float))
    static = F[:, :1] if static_n is None else np.asarray(static_n, dtype=float).reshape(-1, 1)
    dyn = (F - static).sum(axis=0)
    n = dyn.size
    pad = int(np.ceil(fs_hz / (mob.frequency_hz[1] - mob.frequency_hz[0])))  # one mobility window
    n_fft = sfft.next_fast_len(n + pad)
    spec = sfft.rfft(dyn, n_fft)
    f = sfft.rfftfreq(n_fft, 1.0 / fs_hz)
    out = np.empty((mob.values.shape[0], n))
    for r in range(mob.values.shape[0]):
        lo, hi = prediction_band_hz(mob, r, fs_hz, band_hz, taper_hz)
        m = (np.interp(f, mob.frequency_hz, mob.values[r].real, right=0.0)
             + 1j * np.interp(f, mob.frequency_hz, mob.values[r].imag, right=0.0))
        out[r] = sfft.irfft(m * _taper(f, lo, hi, taper_hz) * spec, n_fft)[:n]
    return out


@dataclass
class RailMobilities:
    """Mobilities of drop tests on each rail at the defect, to the same receivers: each rail's
    force goes through its own (``left``, ``right``). Quacks like a Mobility where the receivers
    and the band warnings are asked for."""
    left: Mobility
    right: Mobility

    def __post_init__(self):
        if list(self.left.receivers) != list(self.right.receivers):
            raise ValueError(f"the left and right rails' mobilities have different receivers: "
                             f"{self.left.receivers} and {self.right.receivers}")

    @property
    def receivers(self) -> list:
        return list(self.left.receivers)

    def band_warnings(self) -> list[str]:
        return [f"{rail} rail: {w}" for rail in ("left", "right") for w in getattr(self, rail).band_warnings()]


def predict_passage(forces, mob, fs_out=None, band_hz=None, taper_hz: float = 2.0):
    """(time [s], velocity [m/s] [n_receivers, n]) of a passage at every receiver.

    forces: a PassageResult or a ForceRecord; fs_out [Hz]: resample the forces to this rate
    first (None: their rate). mob: a Mobility (a drop test on one rail, taken for both rails:
    the force is ForceRecord.total_dynamic_force_n) or RailMobilities (a drop test on each rail:
    v = M_left · F_left + M_right · F_right). In the simulated world a one-rail drop test taken
    for both rails over-predicts the ground's PPV by ~6 dB; the two-rail sum is within 0.4 dB.
    """
    rec = force_record(forces, fs_out)
    if isinstance(mob, RailMobilities):
        v = sum(predict_velocity(getattr(mob, r), rec.rail_dynamic_force_n(r), rec.fs_hz, static_n=0.0,
                                 band_hz=band_hz, taper_hz=taper_hz) for r in ("left", "right"))
        return rec.time_s, v
    v = predict_velocity(mob, rec.total_dynamic_force_n(), rec.fs_hz, static_n=0.0, band_hz=band_hz,
                         taper_hz=taper_hz)
    return rec.time_s, v


# --------------------------------------------------------------------------------------------
# the forces CSV of railvib simulate --out, read back by railvib predict

def write_forces_csv(path, rec: ForceRecord) -> pathlib.Path:
    """Write ``rec`` as CSV: ``time_s,<name>_n,...,<name>_static_n,...,contacts_per_row``, every
    value with as many digits as it takes to read back the same float (reading gives the same
    forces, hence the same prediction, bit for bit). Readable by railvib.io.tabular.read_csv."""
    path = pathlib.Path(path)
    names = rec.names or [f"row{i + 1}" for i in range(rec.force_n.shape[0])]
    header = (["time_s"] + [f"{n}_n" for n in names] + [f"{n}{STATIC_SUFFIX}" for n in names]
              + [CONTACTS_COLUMN])
    tail = ",".join(repr(float(s)) for s in rec.static_n) + f",{int(rec.contacts_per_row)}"
    with path.open("w", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for t, row in zip(rec.time_s.tolist(), rec.force_n.T.tolist()):
            fh.write(repr(t) + "," + ",".join(map(repr, row)) + "," + tail + "\n")
    return path


#: a static wheel load below this [N] is no rail vehicle's (a tram wheel carries 20–60 kN)
MIN_PLAUSIBLE_WHEEL_LOAD_N = 1e3


def is_force_column(name: str) -> bool:
    """A column header that says force: ``<name>_n`` (railvib simulate), ``<name>_kn``, one with
    "force" in it, or a unit in brackets ``[N]`` / ``(kN)``."""
    low = name.strip().lower()
    return (low.endswith(("_n", "_kn", "[n]", "(n)", "[kn]", "(kn)")) or "force" in low) and low != CONTACTS_COLUMN


def read_forces_csv(path) -> tuple[ForceRecord, list[str]]:
    """(ForceRecord, warnings) of a forces CSV from railvib simulate --out, through the project's
    validated reader (railvib.io.tabular.read_csv). Columns ``<name>_static_n`` (constant) give each
    row's static load and ``contacts_per_row`` (a constant integer) the contacts; an older CSV
    without them is read with the static load taken from the first sample of each row and
    DEFAULT_CONTACTS_PER_ROW, with a warning. The rate is the time column's, to 1 µHz when it is
    that close to a multiple of 1 µHz (as PassageResult.sample_rate_hz)."""
    from railvib.io.tabular import RecordError, read_csv
    r = read_csv(path)
    cols = dict(zip(r.channels, r.v_m_s))
    warnings = []
    static_cols = [c for c in r.channels if c.endswith(STATIC_SUFFIX)]
    rows = [c for c in r.channels if c not in static_cols and c != CONTACTS_COLUMN]
    if not rows:
        raise RecordError(f"{path}: no force column; columns are {r.channels}")
    not_forces = [c for c in rows if not is_force_column(c) or c.lower().endswith(("kn", "kn]", "kn)"))]
    if not_forces:
        raise RecordError(f"{path}: column{'s' if len(not_forces) > 1 else ''} {', '.join(not_forces)} "
                          f"{'are' if len(not_forces) > 1 else 'is'} not a force in N: expected the forces CSV of "
                          "railvib simulate --out (time_s, <wheelset>_n, <wheelset>_static_n, contacts_per_row); "
                          "a velocity record is for railvib analyze")

    def constant(name):
        v = cols[name]
        if np.any(v != v[0]):
            raise RecordError(f"{path}: column {name!r}: expected one value on every row, got "
                              f"{v.min():g} to {v.max():g}")
        return float(v[0])

    if CONTACTS_COLUMN in cols:
        c = constant(CONTACTS_COLUMN)
        if not (c == int(c) and c >= 1):
            raise RecordError(f"{path}: column {CONTACTS_COLUMN!r}: expected an integer >= 1, got {c:g}")
        contacts = int(c)
    else:
        contacts = None
    if static_cols:
        static = []
        for name in rows:
            s = (name[:-2] if name.endswith("_n") else name) + STATIC_SUFFIX
            if s not in cols:
                raise RecordError(f"{path}: force column {name!r} has no static load column {s!r}")
            static.append(constant(s))
        static = np.array(static)
    else:
        static = np.array([cols[name][0] for name in rows])
        warnings.append(f"{path}: no static load columns (<wheelset>{STATIC_SUFFIX}; an older railvib simulate "
                        "CSV): the static load of each wheelset was taken from its first sample")
    if contacts is None:
        contacts = DEFAULT_CONTACTS_PER_ROW
        warnings.append(f"{path}: no {CONTACTS_COLUMN!r} column: each force column taken as "
                        f"{DEFAULT_CONTACTS_PER_ROW} wheel/rail contacts (one wheel on one rail of the symmetric "
                        "half-vehicle; the defect loads both rails)")
    if np.max(np.abs(static)) < MIN_PLAUSIBLE_WHEEL_LOAD_N:
        warnings.append(f"{path}: implausible: static wheel loads up to {np.max(np.abs(static)):.3g} N < "
                        f"{MIN_PLAUSIBLE_WHEEL_LOAD_N:g} N — is the file a wheel/rail force in N?")
    fs = r.fs_hz
    if abs(fs - round(fs, 6)) <= 1e-9 * fs:
        fs = round(fs, 6)
    n = r.v_m_s.shape[1]
    force = np.array([cols[name] for name in rows])
    names = [name[:-2] if name.endswith("_n") else name for name in rows]
    return ForceRecord(r.t0_s + np.arange(n) / fs, force, fs, static, contacts, names), warnings
