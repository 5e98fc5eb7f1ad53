"""DIN 4150-2 (1999): human exposure to vibration in buildings.

Clauses implemented (formulas: shared/notes/standards.md):

- KB_F(t): running r.m.s. of KB(t) with the time constant TAU_S ("Fast"), KB_Fmax its maximum;
- clock cycles of CYCLE_S: KB_FTi = max KB_F in cycle i; KB_FTm = sqrt(mean KB_FTi²) where a
  cycle maximum <= CYCLE_THRESHOLD counts as 0 but still counts in N; incomplete cycles are dropped;
- KB_FTr = sqrt((1/T_r) Σ_j T_e,j KB_FTm,j²), T_r = 16 h by day (06–22), 8 h by night (22–06);
- Table 1 (A_u, A_o, A_r) per area type, day and night;
- procedure: KB_Fmax <= A_u: met; KB_Fmax > A_o: not met; otherwise KB_FTr <= A_r decides;
- rail traffic: A_o is no pass/fail criterion; surface trams / light rail: A_u and A_r × 1.5;
  at night a single KB_FTi > RAIL_NIGHT_INVESTIGATE flags "investigate the cause".
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType
from typing import Sequence

TAU_S = 0.125                 #: time constant of KB_F ("Fast") [s]
CYCLE_S = 30.0                #: clock interval (Takt) [s]
CYCLE_THRESHOLD = 0.1         #: KB_FTi at or below this enters KB_FTm as 0 [-]
REFERENCE_PERIOD_S = MappingProxyType({"day": 16 * 3600.0, "night": 8 * 3600.0})  #: T_r [s]
SURFACE_TRAM_FACTOR = 1.5     #: factor on A_u and A_r for surface trams / light rail [-]
RAIL_NIGHT_INVESTIGATE = 0.6  #: a night KB_FTi above this (surface rail) asks to investigate [-]


class Area(str, Enum):
    INDUSTRIAL = "industrial"
    COMMERCIAL = "commercial"
    MIXED = "mixed"            # core / mixed / village areas
    RESIDENTIAL = "residential"
    SPECIAL = "special"        # hospitals, spas


class Source(str, Enum):
    GENERAL = "general"            # all sources: A_o is a criterion
    RAIL = "rail"                  # rail traffic (1999 rules): A_o not a criterion
    SURFACE_TRAM = "surface_tram"  # rail rules, A_u and A_r × 1.5


#: DIN 4150-2:1999 Table 1: (A_u, A_o, A_r) [-] by area and period.
TABLE_1 = MappingProxyType({
    (Area.INDUSTRIAL, "day"): (0.4, 6.0, 0.2),   (Area.INDUSTRIAL, "night"): (0.3, 0.6, 0.15),
    (Area.COMMERCIAL, "day"): (0.3, 6.0, 0.15),  (Area.COMMERCIAL, "night"): (0.2, 0.4, 0.1),
    (Area.MIXED, "day"): (0.2, 5.0, 0.1),        (Area.MIXED, "night"): (0.15, 0.3, 0.07),
    (Area.RESIDENTIAL, "day"): (0.15, 3.0, 0.07), (Area.RESIDENTIAL, "night"): (0.1, 0.2, 0.05),
    (Area.SPECIAL, "day"): (0.1, 3.0, 0.05),     (Area.SPECIAL, "night"): (0.1, 0.15, 0.05),
})


@dataclass(frozen=True)
class Limits:
    """Table 1 values in force after the rail rules [-]; ``a_o_is_criterion`` False for rail."""
    a_u: float
    a_o: float
    a_r: float
    a_o_is_criterion: bool


def limits(area: Area | str, period: str, source: Source | str = Source.SURFACE_TRAM) -> Limits:
    """A_u, A_o, A_r for ``area`` and ``period`` ("day" | "night") with the rules of ``source``."""
    area, source = Area(area), Source(source)
    if period not in REFERENCE_PERIOD_S:
        raise ValueError(f"period {period!r}: expected 'day' or 'night'")
    a_u, a_o, a_r = TABLE_1[(area, period)]
    if source is Source.SURFACE_TRAM:
        a_u, a_r = round(a_u * SURFACE_TRAM_FACTOR, 12), round(a_r * SURFACE_TRAM_FACTOR, 12)
    return Limits(a_u, a_o, a_r, a_o_is_criterion=source is Source.GENERAL)


def kb_ftm(cycle_maxima: Sequence[float]) -> float:
    """KB_FTm from the maxima KB_FTi of complete cycles [-]; NaN if there is none."""
    if len(cycle_maxima) == 0:
        return math.nan
    acc = sum((x * x if x > CYCLE_THRESHOLD else 0.0) for x in cycle_maxima)
    return math.sqrt(acc / len(cycle_maxima))


def kb_ftr(kb_ftm_values: Sequence[float], exposure_s: Sequence[float], period: str) -> float:
    """KB_FTr = sqrt((1/T_r) Σ T_e,j KB_FTm,j²) [-]; exposure times T_e,j in s."""
    t_r = REFERENCE_PERIOD_S[period]
    if sum(exposure_s) > t_r * (1 + 1e-12):
        raise ValueError(f"exposure {sum(exposure_s)} s exceeds the {period} reference period {t_r} s")
    return math.sqrt(sum(t * k * k for k, t in zip(kb_ftm_values, exposure_s)) / t_r)


def kb_ftr_trains(kb_ftm_per_train: float, trains_per_hour: float) -> float:
    """KB_FTr for one train class, one 30 s cycle per train: KB_FTm · sqrt(n / 120) [-]."""
    return kb_ftm_per_train * math.sqrt(trains_per_hour * CYCLE_S / 3600.0)


@dataclass(frozen=True)
class Assessment:
    verdict: str                 # "met" | "not met" | "undetermined"
    reason: str                  # the clause that decided, in words
    limits: Limits
    kb_fmax: float
    kb_ftr: float
    investigate: bool = False    # night, rail: a KB_FTi above RAIL_NIGHT_INVESTIGATE
    notes: tuple = field(default=())


def assess(kb_fmax: float, kb_ftr_value: float, lim: Limits, *, period: str = "day",
           cycle_maxima: Sequence[float] = ()) -> Assessment:
    """The DIN 4150-2 procedure (clause 6.5.2) for the largest axis."""
    investigate = (not lim.a_o_is_criterion and period == "night"
                   and any(x > RAIL_NIGHT_INVESTIGATE for x in cycle_maxima))
    if kb_fmax <= lim.a_u:
        return Assessment("met", f"KB_Fmax {kb_fmax:.3f} <= A_u {lim.a_u:.3g}", lim, kb_fmax, kb_ftr_value,
                          investigate)
    if lim.a_o_is_criterion and kb_fmax > lim.a_o:
        return Assessment("not met", f"KB_Fmax {kb_fmax:.3f} > A_o {lim.a_o:.3g}", lim, kb_fmax, kb_ftr_value,
                          investigate)
    if math.isnan(kb_ftr_value):
        return Assessment("undetermined", f"KB_Fmax {kb_fmax:.3f} > A_u {lim.a_u:.3g} and KB_FTr unknown "
                          "(no complete 30 s cycle)", lim, kb_fmax, kb_ftr_value, investigate)
    if kb_ftr_value <= lim.a_r:
        return Assessment("met", f"A_u < KB_Fmax and KB_FTr {kb_ftr_value:.3f} <= A_r {lim.a_r:.3g}", lim,
                          kb_fmax, kb_ftr_value, investigate)
    return Assessment("not met", f"A_u < KB_Fmax and KB_FTr {kb_ftr_value:.3f} > A_r {lim.a_r:.3g}", lim,
                      kb_fmax, kb_ftr_value, investigate)
