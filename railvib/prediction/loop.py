"""Monitoring and prediction as one loop, offline: the passages of a record, each predicted at its
measured speed and vehicle, compared with what was measured.

For every passage the comparator's core finds (railvib.analyze.record_passages: detection, speed
and vehicle from the axle impacts), the wheel/rail forces of that vehicle at that speed over the
site's defect are simulated (railvib.physics) and turned into velocities at the site's receivers
(railvib.prediction.predict.predict_passage); PPV, KB_Fmax and VdB measured in the passage's
window and predicted are compared in dB (railvib.monitoring.passage_compare) with running
statistics per receiver. Passages without a measured speed are predicted at ``nominal_speed_m_s``
if given, and say so (speed_method "nominal"), else skipped.

With ``interval_samples`` > 0 every passage is also predicted with its interval
(railvib.prediction.uncertainty: the assumed vehicle/track values, the Hertz constant, the
speed's uncertainty from the axle impacts and the mobility's random error drawn), and each
receiver says whether the measured PPV lies inside it (``ppv_interval_mm_s``, ``ppv_inside``).
"""
from __future__ import annotations

import math
import time

import numpy as np

from railvib.monitoring.passage_compare import ErrorStats, compare, metrics_of
from railvib.prediction.uncertainty import passage_intervals


def compare_record(record, mob, defect, vehicles=None, track: str = "ballasted", nominal_speed_m_s=math.nan,
                   nominal_vehicle: str = "t2006", receivers=None, fs_out_hz: float = 2048.0,
                   pad_s: float = 1.0, interval_samples: int = 0, confidence: float = 0.9) -> dict:
    """{"passages": [...], "error_stats": {...}, "timing_s": {...}} for a record (railvib.io
    .tabular Record: channels named like the mobility's receivers, m/s) and a Defect ``defect``."""
    from railvib.analyze import comparator_settings, record_passages
    from railvib.evaluation import EvaluationSettings
    from railvib.physics import simulate_passage
    from railvib.prediction.predict import predict_passage
    names = [r for r in (receivers or mob.receivers) if r in record.channels]
    if not names:
        raise ValueError(f"no channel of the record is a receiver of the mobility ({', '.join(mob.receivers)})")
    rows = [record.channels.index(r) for r in names]
    timing = {"detection_speed_s": 0.0, "forces_s": 0.0, "prediction_s": 0.0, "comparison_s": 0.0}
    t = time.perf_counter()
    passages = record_passages(record, comparator_settings(EvaluationSettings(), vehicles=vehicles))
    timing["detection_speed_s"] = time.perf_counter() - t
    stats = ErrorStats()
    out = []
    cache: dict = {}
    for p in passages:
        measured_speed = p["speed_method"] == "axle_spacing" and p["speed_kmh"] is not None
        if measured_speed:
            speed, vehicle, method = p["speed_kmh"] / 3.6, p["vehicle"], "axle_spacing"
        elif math.isfinite(nominal_speed_m_s):
            speed, vehicle, method = nominal_speed_m_s, p["vehicle"] or nominal_vehicle, "nominal"
        else:
            out.append({**_head(p), "skipped": f"no measured speed ({p['speed_note'] or p['speed_method']})"})
            continue
        t = time.perf_counter()
        key = (vehicle, round(speed, 3))
        if key not in cache:
            cache[key] = simulate_passage(vehicle, track, defect, speed)
        res = cache[key]
        timing["forces_s"] += time.perf_counter() - t
        t = time.perf_counter()
        _, v_pred = predict_passage(res, mob, fs_out=fs_out_hz)
        timing["prediction_s"] += time.perf_counter() - t
        t = time.perf_counter()
        i0 = max(int((p["start_s"] - record.t0_s - pad_s) * record.fs_hz), 0)
        i1 = min(int((p["end_s"] - record.t0_s + pad_s) * record.fs_hz), record.v_m_s.shape[1])
        measured = metrics_of(record.v_m_s[rows, i0:i1], record.fs_hz, names)
        pred_rows = [list(mob.receivers).index(r) for r in names]
        predicted = metrics_of(v_pred[pred_rows], fs_out_hz, names)
        comps = compare(measured, predicted)
        stats.add(comps)
        timing["comparison_s"] += time.perf_counter() - t
        rows_out = [c.as_dict() for c in comps]
        if interval_samples:
            t = time.perf_counter()
            sd = (p["speed_uncertainty_kmh"] or 0.0) / 3.6 if measured_speed else 0.0
            ivs = passage_intervals(vehicle, track, defect, speed, sd, mob, [r["receiver"] for r in rows_out],
                                    interval_samples, confidence, fs_out_hz,
                                    measured_ppv_m_s={n: m["ppv"] for n, m in measured.items()},
                                    seed_text=str(p["passage_id"]))
            for row in rows_out:
                iv = ivs[row["receiver"]]
                row.update(ppv_interval_mm_s=[x * 1e3 for x in iv.ppv_m_s],
                           ppv_measured_mm_s=measured[row["receiver"]]["ppv"] * 1e3, ppv_inside=bool(iv.inside),
                           largest_source=iv.largest_source)
            timing["interval_s"] = timing.get("interval_s", 0.0) + time.perf_counter() - t
        out.append({**_head(p), "vehicle": vehicle, "speed_kmh": speed * 3.6, "speed_method": method,
                    "receivers": rows_out})
    return {"passages": out, "error_stats": stats.as_dict(), "timing_s": timing}


def _head(p: dict) -> dict:
    return {"passage_id": p["passage_id"], "start_s": p["start_s"], "end_s": p["end_s"],
            "vehicle": p["vehicle"], "vehicle_score": p["vehicle_score"], "speed_kmh": p["speed_kmh"],
            "speed_uncertainty_kmh": p["speed_uncertainty_kmh"], "speed_method": p["speed_method"]}


def error_table(stats: dict, metric: str = "ppv") -> list[str]:
    """Lines of a table: receiver, passages, mean, std, min, max of the dB error of ``metric``."""
    lines = [f"{'receiver':<16} {'n':>3} {'mean dB':>8} {'std dB':>7} {'min':>6} {'max':>6}"]
    for r, by in stats.items():
        s = by.get(metric)
        if not s:
            continue
        std = "" if s["std_db"] is None or not np.isfinite(s["std_db"]) else f"{s['std_db']:7.2f}"
        lines.append(f"{r:<16} {s['n']:>3} {s['mean_db']:8.2f} {std:>7} {s['min_db']:6.2f} {s['max_db']:6.2f}")
    return lines


def interval_coverage(passages: list[dict]) -> dict:
    """The share of passages × receivers whose measured PPV lies inside its predicted interval,
    with its binomial standard error, and the median width (high / low) [-]."""
    inside = [r["ppv_inside"] for p in passages for r in p.get("receivers", []) if "ppv_inside" in r]
    ratios = [r["ppv_interval_mm_s"][1] / r["ppv_interval_mm_s"][0] for p in passages
              for r in p.get("receivers", []) if "ppv_inside" in r and r["ppv_interval_mm_s"][0]]
    n = len(inside)
    c = sum(inside) / n if n else math.nan
    return {"n": n, "coverage": c, "standard_error": math.sqrt(c * (1 - c) / n) if n else math.nan,
            "median_ratio": float(np.median(ratios)) if ratios else math.nan}
