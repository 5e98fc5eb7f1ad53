"""Judging measured or predicted velocity against DIN 4150-3 and DIN 4150-2.

:class:`EvaluationSettings` holds the choices a consultant makes (area, period, building line,
location, ...); :func:`evaluate` turns the meter's :class:`~railvib.signal.meter.ChannelResult`
of each channel into the report that ``railvib analyze --json`` prints. Defaults are the seeds'
case: DIN 4150-3 line 2, foundation, short-term; DIN 4150-2 residential area, day, surface tram.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass


from railvib.signal.meter import ChannelResult, spectrum_dominant_frequency
from railvib.standards import din4150_2, din4150_2_2023, din4150_3, din45669_1

EDITIONS = ("1999", "2023")   #: DIN 4150-2 (1999) and the draft E DIN 4150-2:2023-08


@dataclass(frozen=True)
class EvaluationSettings:
    line: int = 2                          # DIN 4150-3 building line 1 | 2 | 3
    location: str = "foundation"           # foundation | top_floor | floor_slab
    duration: str = "short_term"           # short_term | long_term
    area: str = "residential"              # DIN 4150-2 Table 1 row
    period: str = "day"                    # day | night
    source: str = "surface_tram"           # general | road | rail | surface_tram | underground_rail
    cycles: str = "clock"                  # clock: 30 s cycles | passage: the record is one cycle
    trains_per_hour: float | None = None   # None: the record stands for the whole period
    frequency_method: str = "zero_crossings"  # zero_crossings | spectrum
    edition: str = "1999"                  # DIN 4150-2 edition: 1999 | 2023 (draft)
    train_kind: str = "tram_metro"         # 2023, rail: row of Table 2 (α)
    uncertainty_rule: bool = True          # 1999: KB_Fmax within 15 % above A_u is met as a rule

    def __post_init__(self):
        din4150_3.guideline_mm_s(10.0, self.line, self.location, self.duration)  # validates
        din4150_2.limits(self.area, self.period, self.source)
        if self.edition not in EDITIONS:
            raise ValueError(f"DIN 4150-2 edition {self.edition!r}: expected 1999 or 2023")
        if self.edition == "2023":
            din4150_2_2023.train_weighting(self.train_kind)
            if self.source == "surface_tram":
                raise ValueError("source surface_tram is the 1999 edition's ×1.5 rule; the 2023 draft weights "
                                 "trains by kind instead: use source rail (or underground_rail) and train_kind")
            if self.is_rail and (self.cycles != "passage" or self.trains_per_hour is None):
                raise ValueError("the 2023 draft counts one interval per passage (6.5.3.2): rail needs "
                                 "cycles passage and trains_per_hour")
        if self.cycles not in ("clock", "passage"):
            raise ValueError(f"cycles {self.cycles!r}: expected 'clock' or 'passage'")
        if self.frequency_method not in ("zero_crossings", "spectrum"):
            raise ValueError(f"frequency method {self.frequency_method!r}: expected zero_crossings or spectrum")
        if self.trains_per_hour is not None and not (0 < self.trains_per_hour <= 120):
            raise ValueError(f"trains per hour {self.trains_per_hour}: expected 0 < n <= 120")

    @property
    def is_rail(self) -> bool:
        return din4150_2.Source(self.source) in din4150_2.RAIL_SOURCES

    @property
    def alignment(self) -> str:
        return "underground" if self.source == "underground_rail" else "surface"

    @property
    def din4150_3_class(self) -> str:
        return din4150_3.describe(self.line, self.location, self.duration)

    @property
    def din4150_2_class(self) -> str:
        extra = f", {self.train_kind.replace('_', ' ')}" if self.edition == "2023" and self.is_rail else ""
        return f"{self.area}, {self.period}, {self.source.replace('_', ' ')}{extra} (DIN 4150-2:{self.edition})"


def ppv_limit_m_s(frequency_hz: float, s: EvaluationSettings) -> float:
    """DIN 4150-3 guideline [m/s] at a dominant frequency; unknown frequency → the lowest value."""
    f = frequency_hz if math.isfinite(frequency_hz) else din4150_3.CORNER_FREQUENCIES_HZ[0]
    return din4150_3.guideline_mm_s(f, s.line, s.location, s.duration) * 1e-3


def evaluate(result: ChannelResult, s: EvaluationSettings, v_m_s=None, fs_hz=None) -> dict:
    """The report of one channel (the ``channels.<name>`` object of ``railvib analyze --json``)."""
    if result.duration_s < din4150_2.TAU_S:
        raise ValueError(f"channel {result.name!r}: record of {result.duration_s:.3f} s is shorter than "
                         f"the KB_F time constant {din4150_2.TAU_S} s")
    freq, method = result.dominant_frequency_hz, result.frequency_method
    if s.frequency_method == "spectrum" and v_m_s is not None:
        freq, method = spectrum_dominant_frequency(v_m_s, fs_hz), "spectrum"
    if not math.isfinite(freq):
        method = "unknown (lowest guideline value used)"
    v3 = din4150_3.assess(result.ppv_mm_s, freq if math.isfinite(freq) else 1.0, s.line, s.location, s.duration)

    if not math.isfinite(result.kb_fmax):  # no KB chain (sample rate below 200 Hz)
        lim = din4150_2.limits(s.area, s.period, s.source)
        return {**_din4150_3_part(result, s, freq, method, v3),
                "din4150_2": {"class": s.din4150_2_class, "a_u": lim.a_u, "a_o": lim.a_o,
                              "a_o_is_criterion": lim.a_o_is_criterion, "a_r": lim.a_r, "kb_ftr": None,
                              "exposure_s": None, "verdict": "not evaluated",
                              "reason": "sample rate below the 200 Hz DIN 45669-1 needs", "investigate": False}}
    if s.cycles == "passage":
        maxima = [result.kb_fmax]
        cycles_per_train = 1
    else:
        maxima = result.cycle_maxima
        cycles_per_train = len(maxima)
    kb_ftm = din4150_2.kb_ftm(maxima)
    t_r = din4150_2.REFERENCE_PERIOD_S[s.period]
    if s.trains_per_hour is None:
        exposure = t_r
    else:
        exposure = min(t_r, s.trains_per_hour * t_r / 3600.0 * cycles_per_train * din4150_2.CYCLE_S)
    notes = list(v3.notes)
    within = False
    if s.edition == "2023":
        kb_fmax_assessed, kb_ftr, lim, a2, kb_ftm = _assess_2023(result, s, maxima, exposure)
    else:
        kb_fmax_assessed = result.kb_fmax
        kb_ftr = din4150_2.kb_ftr([kb_ftm], [exposure], s.period) if math.isfinite(kb_ftm) else math.nan
        lim = din4150_2.limits(s.area, s.period, s.source)
        a2 = din4150_2.assess(result.kb_fmax, kb_ftr, lim, period=s.period, cycle_maxima=maxima,
                              uncertainty_rule=s.uncertainty_rule)
        within = a2.within_uncertainty
    if result.kb_indicative:
        notes.append(f"KB values {din45669_1.INDICATIVE_NOTE}")
    return {
        "ppv_mm_s": result.ppv_mm_s,
        "peak_time_s": result.peak_time_s,
        "kb_fmax": result.kb_fmax,
        "kb_fmax_time_s": result.kb_fmax_time_s,
        "kb_ftm": _num(kb_ftm),
        "cycles": len(maxima),
        "dominant_frequency_hz": _num(freq),
        "frequency_method": method,
        "vdb_max": _num(result.vdb_max),
        "din4150_3": {"class": s.din4150_3_class, "limit_mm_s": v3.limit_mm_s,
                      "utilisation": v3.utilisation, "verdict": v3.verdict,
                      "ppv_filter": result.ppv_filter, "notes": list(v3.notes)},
        "din4150_2": {"class": s.din4150_2_class, "edition": s.edition, "a_u": lim.a_u,
                      "a_o": lim.a_o, "a_o_is_criterion": lim.a_o_is_criterion, "a_r": lim.a_r,
                      "kb_fmax_assessed": _num(kb_fmax_assessed),
                      "kb_ftr": _num(kb_ftr), "exposure_s": exposure, "verdict": a2.verdict,
                      "reason": a2.reason, "investigate": getattr(a2, "investigate", False),
                      "within_uncertainty": within, "notes": notes},
    }


def _assess_2023(result, s: EvaluationSettings, maxima, exposure_s):
    """E DIN 4150-2:2023: rail as one interval per passage with KB_Fmax = 1.5 KB_FTm,Zug and α of
    Table 2; other sources: the draft's Table 1 and procedure (no 15 % shortcut)."""
    if s.is_rail:
        k = din4150_2_2023.category_kb_ftm(maxima)
        trains = round(s.trains_per_hour * din4150_2.REFERENCE_PERIOD_S[s.period] / 3600.0)
        alpha = din4150_2_2023.train_weighting(s.train_kind, s.alignment)
        kb_ftr = din4150_2_2023.railway_kb_ftr([k], [trains], [alpha], s.period)
        kb_fmax = din4150_2_2023.railway_kb_fmax([k])
        lim = din4150_2_2023.limits(s.area, s.period, rail=True, alignment=s.alignment)
        return kb_fmax, kb_ftr, lim, din4150_2_2023.assess(kb_fmax, kb_ftr, lim), k
    kb_ftm = din4150_2.kb_ftm(maxima)
    kb_ftr = din4150_2.kb_ftr([kb_ftm], [exposure_s], s.period) if math.isfinite(kb_ftm) else math.nan
    lim = din4150_2_2023.limits(s.area, s.period, rail=False)
    return result.kb_fmax, kb_ftr, lim, din4150_2_2023.assess(result.kb_fmax, kb_ftr, lim), kb_ftm


def _din4150_3_part(result, s, freq, method, v3) -> dict:
    return {"ppv_mm_s": result.ppv_mm_s, "peak_time_s": result.peak_time_s, "kb_fmax": None,
            "kb_fmax_time_s": None, "kb_ftm": None, "cycles": 0, "dominant_frequency_hz": _num(freq),
            "frequency_method": method, "vdb_max": _num(result.vdb_max),
            "din4150_3": {"class": s.din4150_3_class, "limit_mm_s": v3.limit_mm_s, "utilisation": v3.utilisation,
                          "verdict": v3.verdict}}


def _num(x):
    """JSON-safe float: NaN → None."""
    x = float(x)
    return x if math.isfinite(x) else None


def settings_dict(s: EvaluationSettings) -> dict:
    return asdict(s)


def worst(report_channels: dict) -> dict:
    """Largest utilisation (DIN 4150-3) and largest KB_Fmax (DIN 4150-2, largest axis decides)."""
    if not report_channels:
        return {}
    u = max(report_channels, key=lambda c: report_channels[c]["din4150_3"]["utilisation"])
    kb = {c: r["kb_fmax"] for c, r in report_channels.items() if r["kb_fmax"] is not None}
    if not kb:
        return {"din4150_3_channel": u, "din4150_3_verdict": report_channels[u]["din4150_3"]["verdict"]}
    k = max(kb, key=kb.get)
    return {"din4150_3_channel": u, "din4150_3_verdict": report_channels[u]["din4150_3"]["verdict"],
            "din4150_2_channel": k, "din4150_2_verdict": report_channels[k]["din4150_2"]["verdict"]}


