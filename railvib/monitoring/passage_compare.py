"""Measured against predicted, per passage and receiver: PPV, KB_Fmax, VdB and their ratio in dB.

The comparison the hybrid method is judged by: for a detected passage, the measured velocity at a
receiver and the velocity predicted there from the simulated wheel/rail forces (at the estimated
speed and vehicle) through the site's mobility. The error of a metric is 20·log10(predicted /
measured) [dB] (VdB: the difference of the levels); :class:`ErrorStats` keeps running statistics
of it per receiver (count, mean, standard deviation, min, max: Welford's algorithm), which is
what a consultant reads to trust or not the prediction at a site.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

METRICS = ("ppv", "kb_fmax", "vdb")


def db_ratio(predicted: float, measured: float) -> float:
    """20·log10(predicted/measured) [dB]; NaN when either is missing or not positive."""
    if not (predicted > 0 and measured > 0) or not (math.isfinite(predicted) and math.isfinite(measured)):
        return math.nan
    return 20.0 * math.log10(predicted / measured)


@dataclasses.dataclass
class ReceiverComparison:
    """One receiver of one passage: measured and predicted PPV [m/s], KB_Fmax [-], VdB [dB re
    1 µin/s], and the errors [dB] (predicted relative to measured)."""
    receiver: str
    measured: dict
    predicted: dict

    @property
    def error_db(self) -> dict:
        out = {}
        for k in METRICS:
            p, m = self.predicted.get(k, math.nan), self.measured.get(k, math.nan)
            out[k] = (p - m) if k == "vdb" and math.isfinite(p) and math.isfinite(m) else (
                db_ratio(p, m) if k != "vdb" else math.nan)
        return out

    def as_dict(self) -> dict:
        def num(x):
            return None if x is None or not math.isfinite(x) else x
        return {"receiver": self.receiver,
                "measured": {k: num(v) for k, v in self.measured.items()},
                "predicted": {k: num(v) for k, v in self.predicted.items()},
                "error_db": {k: num(v) for k, v in self.error_db.items()}}


def metrics_of(v_m_s, fs_hz: float, names) -> dict:
    """{name: {ppv [m/s], kb_fmax, vdb, dominant_frequency_hz}} of velocity rows [n_rows, n] [m/s]."""
    from railvib.signal.meter import analyze_record
    res = analyze_record(np.atleast_2d(v_m_s), fs_hz, channels=list(names), allow_low_rate=fs_hz < 200)
    return {n: {"ppv": r.ppv_m_s, "kb_fmax": r.kb_fmax, "vdb": r.vdb_max,
                "dominant_frequency_hz": r.dominant_frequency_hz} for n, r in ((n, res[n]) for n in names)}


def compare(measured: dict, predicted: dict) -> list[ReceiverComparison]:
    """Receivers present on both sides ({name: metrics dict}), in the measured order."""
    return [ReceiverComparison(n, measured[n], predicted[n]) for n in measured if n in predicted]


@dataclasses.dataclass
class _Running:
    n: int = 0
    mean: float = 0.0
    m2: float = 0.0
    lo: float = math.inf
    hi: float = -math.inf

    def add(self, x: float):
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self.m2 += d * (x - self.mean)
        self.lo, self.hi = min(self.lo, x), max(self.hi, x)

    def as_dict(self) -> dict:
        std = math.sqrt(self.m2 / (self.n - 1)) if self.n > 1 else math.nan
        return {"n": self.n, "mean_db": self.mean if self.n else math.nan, "std_db": std,
                "min_db": self.lo if self.n else math.nan, "max_db": self.hi if self.n else math.nan}


class ErrorStats:
    """Running statistics of the prediction error [dB] per receiver and metric."""

    def __init__(self):
        self._s: dict = {}

    def add(self, comparisons) -> None:
        for c in comparisons:
            for k, e in c.error_db.items():
                if math.isfinite(e):
                    self._s.setdefault((c.receiver, k), _Running()).add(e)

    def get(self, receiver: str, metric: str = "ppv") -> dict:
        return self._s.get((receiver, metric), _Running()).as_dict()

    def as_dict(self) -> dict:
        out: dict = {}
        for (r, k), s in sorted(self._s.items()):
            out.setdefault(r, {})[k] = s.as_dict()
        return out


def measured_of_passage(passage) -> dict:
    """{"<sensor>/<axis>": {"ppv" [m/s], "kb_fmax", "vdb"}} of a closed passage (monitoring
    .comparator.PassageOut: its sensors' peaks and the VdB of its buffered samples)."""
    if isinstance(passage, dict):  # its JSON form (PassageOut.speed_dict, railvib analyze)
        sensors, vdb = passage["sensors"], passage.get("vdb") or {}
    else:
        sensors, vdb = passage.sensors, getattr(passage, "vdb", {}) or {}

    def num(x):
        return math.nan if x is None else float(x)
    return {f"{s}/{a}": {"ppv": num(ppv), "kb_fmax": num(kb), "vdb": num(vdb.get(f"{s}/{a}"))}
            for s, a, ppv, kb in sensors}


#: rate of the predicted velocities [Hz] (or the forces' own rate, if lower)
PREDICTION_RATE_HZ = 2048.0


def predicted_velocity(forces, mob, fs_out_hz: float = PREDICTION_RATE_HZ):
    """(time [s], velocity [m/s] [n_receivers of ``mob``, n], rate [Hz]) predicted from a passage's
    forces (a PassageResult or a ForceRecord) through ``mob`` (a Mobility or RailMobilities), at
    fs_out_hz or the forces' rate if lower: the one pipeline (prediction.predict.predict_passage)."""
    from railvib.prediction.predict import predict_passage
    fs = min(fs_out_hz, forces.fs_hz if hasattr(forces, "fs_hz") else forces.sample_rate_hz)
    t, v = predict_passage(forces, mob, fs_out=fs)
    return t, v, fs


def predicted_of_forces(forces, mob, names, fs_out_hz: float = PREDICTION_RATE_HZ) -> dict:
    """{name: metrics} predicted at the receivers ``names`` of ``mob`` from a passage's forces
    (:func:`predicted_velocity`), by the same meter as the measured side."""
    rows = [list(mob.receivers).index(n) for n in names]
    _, v, fs = predicted_velocity(forces, mob, fs_out_hz)
    return metrics_of(v[rows], fs, names)


def force_record_of_msg(m) -> "ForceRecord":
    """A ForceRecord from a railvib_msgs/WheelRailForce message (as rclpy or a bag decoder gives it)."""
    t0 = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
    return force_record_of_histories([np.asarray(w.force, dtype=float) for w in m.wheelsets], m.sample_rate, t0,
                                     m.rails, [w.name for w in m.wheelsets], [w.rail or "both" for w in m.wheelsets])


def force_record_of_histories(forces_n, fs_hz: float, t0_s: float, rails: str, names, row_rails) -> "ForceRecord":
    """A ForceRecord from published force histories (WheelRailForce): rows [n_rows, n] [N] at fs_hz
    [Hz]; each history starts in the static equilibrium of the passage's simulation, so its first
    sample is its static load; ``rails`` "both" (each row stands for the two rails) or one rail."""
    from railvib.prediction.predict import ForceRecord
    f = np.asarray(forces_n, dtype=float)
    return ForceRecord(t0_s + np.arange(f.shape[1]) / fs_hz, f, float(fs_hz), f[:, 0].copy(),
                       2 if (rails or "both") == "both" else 1, list(names), list(row_rails))
