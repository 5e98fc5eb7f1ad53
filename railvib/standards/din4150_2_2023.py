"""E DIN 4150-2:2023-08 (draft): what changes against the 1999 edition (:mod:`din4150_2`).

Selected as ``edition: 2023``. The meter (KB_F, τ = 0.125 s, 30 s clock cycles) is unchanged;
the assessment changes:

- Table 1: one cell differs, the night A_u of a mixed area is 0.10 (1999: 0.15);
- no 15 % uncertainty shortcut above A_u: the procedure goes on to A_o and A_r;
- rail traffic is compared with A_o like any source; the ×1.5 tram factor is gone, replaced by the
  weighting factor α of Table 2 per kind of train and alignment (surface / underground);
- every passage is one clock interval (6.5.3.2): KB_FTm,Zug of a category of trains is the r.m.s.
  of one maximum per passage, nothing zeroed (Formula 5); KB_Fmax,Zug = 1.5 · KB_FTm,Zug
  (Formula 7) and the railway's KB_Fmax is the largest over the categories (Formula 8);
- KB_FTr = sqrt(Σ n_Zug / N_r · (α_Zug · KB_FTm,Zug)²), N_r = 1920 cycles by day, 960 by night,
  a category with KB_FTm,Zug <= 0.1 entering as 0 (Formula 6); no rest-hours weight for rail;
- a new line is held at night to its own A_o (6.5.3.5): 0.6 on the surface in any area;
  underground, Table 1's night A_o in industrial and commercial areas and 0.3 elsewhere.

Values compared at their printed precision, as in the 1999 module (:func:`din4150_2.keeps_to`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Sequence

from railvib.standards import din4150_2
from railvib.standards.din4150_2 import Area, Limits, keeps_to

EDITION = "2023"
#: Table 1 of the draft: the 1999 table with the mixed area's night A_u at 0.10 [-].
TABLE_1 = MappingProxyType({**din4150_2.TABLE_1, (Area.MIXED, "night"): (0.10, 0.3, 0.07)})
CYCLES_PER_PERIOD = MappingProxyType({"day": 1920, "night": 960})   #: N_r (16 h / 8 h of 30 s cycles)
KB_FMAX_FACTOR = 1.5          #: KB_Fmax,Zug = 1.5 · KB_FTm,Zug (Formula 7) [-]
CATEGORY_THRESHOLD = 0.1      #: a category's KB_FTm,Zug at or below this enters KB_FTr as 0 [-]
#: Table 2: weighting factor α_Zug by kind of train and alignment [-].
TRAIN_WEIGHTING = MappingProxyType({
    "tram_metro": MappingProxyType({"surface": 0.7, "underground": 1.0}),
    "s_bahn": MappingProxyType({"surface": 0.8, "underground": 1.0}),
    "passenger": MappingProxyType({"surface": 0.9, "underground": 1.0}),
    "freight": MappingProxyType({"surface": 1.0, "underground": 1.0}),
    "freight_long": MappingProxyType({"surface": 1.3, "underground": 1.3}),   # freight over 600 m
})
NEW_LINE_NIGHT_A_O = MappingProxyType({"surface": 0.6, "underground": 0.3})   #: 6.5.3.5 [-]
ALIGNMENTS = ("surface", "underground")


def train_weighting(kind: str, alignment: str = "surface") -> float:
    """α_Zug of Table 2 for ``kind`` (tram_metro | s_bahn | passenger | freight | freight_long)."""
    if kind not in TRAIN_WEIGHTING:
        raise ValueError(f"train kind {kind!r}: expected one of {', '.join(TRAIN_WEIGHTING)}")
    if alignment not in ALIGNMENTS:
        raise ValueError(f"alignment {alignment!r}: expected surface or underground")
    return TRAIN_WEIGHTING[kind][alignment]


def limits(area: Area | str, period: str, rail: bool = True, alignment: str = "surface",
           new_line: bool = False) -> Limits:
    """A_u, A_o, A_r of the draft; A_o is a criterion for every source; ``new_line``: the night A_o of
    a line to be built (6.5.3.5)."""
    area = Area(area)
    if period not in CYCLES_PER_PERIOD:
        raise ValueError(f"period {period!r}: expected 'day' or 'night'")
    if alignment not in ALIGNMENTS:
        raise ValueError(f"alignment {alignment!r}: expected surface or underground")
    a_u, a_o, a_r = TABLE_1[(area, period)]
    if rail and new_line and period == "night" and not (
            alignment == "underground" and area in (Area.INDUSTRIAL, Area.COMMERCIAL)):
        a_o = NEW_LINE_NIGHT_A_O[alignment]
    return Limits(a_u, a_o, a_r, a_o_is_criterion=True, investigate_above=None, rest_hours_weighted=not rail)


def category_kb_ftm(passage_maxima: Sequence[float]) -> float:
    """KB_FTm,Zug: r.m.s. of one clock maximum per passage of a category, nothing zeroed (Formula 5) [-]."""
    if len(passage_maxima) == 0:
        return math.nan
    if any(not math.isfinite(x) or x < 0 for x in passage_maxima):
        raise ValueError("passage maxima: expected finite values >= 0")
    return math.sqrt(sum(x * x for x in passage_maxima) / len(passage_maxima))


def railway_kb_fmax(category_kb_ftms: Sequence[float]) -> float:
    """KB_Fmax of a railway: the largest 1.5 · KB_FTm,Zug over its categories (Formulae 7, 8) [-]."""
    return KB_FMAX_FACTOR * max(category_kb_ftms)


def railway_kb_ftr(category_kb_ftms: Sequence[float], trains: Sequence[int], alpha: Sequence[float],
                   period: str) -> float:
    """KB_FTr = sqrt(Σ n_Zug / N_r · (α_Zug · KB_FTm,Zug)²), a category <= 0.1 entering as 0
    (Formula 6); ``trains``: passages of each category in the period (timetable) [-]."""
    if not (len(category_kb_ftms) == len(trains) == len(alpha)):
        raise ValueError("one KB_FTm, train count and α per category")
    n_r = CYCLES_PER_PERIOD[period]
    return math.sqrt(sum(n * (a * (k if k > CATEGORY_THRESHOLD else 0.0)) ** 2
                         for k, n, a in zip(category_kb_ftms, trains, alpha)) / n_r)


@dataclass(frozen=True)
class Assessment2023:
    verdict: str      # "met" | "not met" | "undetermined"
    reason: str
    limits: Limits
    kb_fmax: float
    kb_ftr: float
    edition: str = EDITION


def assess(kb_fmax: float, kb_ftr_value: float, lim: Limits) -> Assessment2023:
    """The draft's procedure: KB_Fmax <= A_u met; > A_o not met; otherwise KB_FTr <= A_r decides
    (no 15 % shortcut)."""
    if keeps_to(kb_fmax, lim.a_u):
        return Assessment2023("met", f"KB_Fmax {kb_fmax:.3f} <= A_u {lim.a_u:.3g}", lim, kb_fmax, kb_ftr_value)
    if not keeps_to(kb_fmax, lim.a_o):
        return Assessment2023("not met", f"KB_Fmax {kb_fmax:.3f} > A_o {lim.a_o:.3g}", lim, kb_fmax, kb_ftr_value)
    if math.isnan(kb_ftr_value):
        return Assessment2023("undetermined", f"KB_Fmax {kb_fmax:.3f} > A_u {lim.a_u:.3g} and KB_FTr unknown",
                              lim, kb_fmax, kb_ftr_value)
    if keeps_to(kb_ftr_value, lim.a_r):
        return Assessment2023("met", f"A_u < KB_Fmax and KB_FTr {kb_ftr_value:.3f} <= A_r {lim.a_r:.3g}", lim,
                              kb_fmax, kb_ftr_value)
    return Assessment2023("not met", f"A_u < KB_Fmax and KB_FTr {kb_ftr_value:.3f} > A_r {lim.a_r:.3g}", lim,
                          kb_fmax, kb_ftr_value)
