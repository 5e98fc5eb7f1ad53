"""DIN 4150-2 (1999): human exposure to vibration in buildings.

Clauses implemented (formulas: shared/notes/standards.md):

- KB_F(t): running r.m.s. of KB(t) with the time constant TAU_S ("Fast"), KB_Fmax its maximum;
- clock cycles of CYCLE_S: KB_FTi = max KB_F in cycle i; KB_FTm = sqrt(mean KB_FTi²) where a
  cycle maximum <= CYCLE_THRESHOLD counts as 0 but still counts in N; incomplete cycles are dropped;
- KB_FTr = sqrt((1/T_r) Σ_j T_e,j KB_FTm,j²), T_r = 16 h by day (06–22), 8 h by night (22–06);
- Table 1 (A_u, A_o, A_r) per area type, day and night;
- procedure (6.2, Figure 2): KB_Fmax <= A_u: met; KB_Fmax above A_u by no more than the 15 %
  measurement uncertainty of 5.4: met as a rule (Annex C example 3: 0.17 against A_u 0.15);
  KB_Fmax > A_o: not met; otherwise KB_FTr <= A_r decides;
- values are compared as the standard prints them: rounded half up to the decimals of the guide
  value (2; 3 for the ×1.5 tram values), so Annex C example 4's KB_FTr 0.154 keeps to A_r 0.15;
- rest hours (3.7.4, Formula 5): exposure by day in 06–07 and 19–22 on working days, and all day
  on Sundays and holidays, counts twice in KB_FTr — not for road or rail traffic (6.5.2, 6.5.3.1);
- rail traffic (6.5.3): A_o is no pass/fail criterion; surface trams / light rail: A_u and A_r
  × 1.5; at night a single KB_FTi above 0.6 on a surface line (any area), or above 0.3 on an
  underground line (mixed, residential and special areas), asks to investigate the cause.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from decimal import ROUND_HALF_UP, Decimal
from enum import Enum
from types import MappingProxyType
from typing import Sequence

TAU_S = 0.125                 #: time constant of KB_F ("Fast") [s]
CYCLE_S = 30.0                #: clock interval (Takt) [s]
CYCLE_THRESHOLD = 0.1         #: KB_FTi at or below this enters KB_FTm as 0 [-]
REFERENCE_PERIOD_S = MappingProxyType({"day": 16 * 3600.0, "night": 8 * 3600.0})  #: T_r [s]
SURFACE_TRAM_FACTOR = 1.5     #: factor on A_u and A_r for surface trams / light rail [-]
RAIL_NIGHT_INVESTIGATE = 0.6  #: a night KB_FTi above this (surface rail) asks to investigate [-]
UNDERGROUND_NIGHT_INVESTIGATE = 0.3  #: the same for an underground line, rows 3–5 of Table 1 [-]
MEASUREMENT_UNCERTAINTY = 0.15  #: relative uncertainty of a measured KB value (5.4) [-]
REST_HOURS_WEIGHT = 2.0       #: weight of exposure in the rest hours in KB_FTr (Formula 5) [-]
GUIDE_DECIMALS = 2            #: decimals Table 1 prints its values with
RAISED_DECIMALS = 3           #: decimals of the ×1.5 tram values (0.075, 0.105, 0.225)


class Area(str, Enum):
    INDUSTRIAL = "industrial"
    COMMERCIAL = "commercial"
    MIXED = "mixed"            # core / mixed / village areas
    RESIDENTIAL = "residential"
    SPECIAL = "special"        # hospitals, spas


class Source(str, Enum):
    GENERAL = "general"            # all sources: A_o is a criterion, rest hours count twice
    ROAD = "road"                  # the general procedure without the rest-hours weight (6.5.2)
    RAIL = "rail"                  # rail traffic (1999 rules): A_o not a criterion
    SURFACE_TRAM = "surface_tram"  # rail rules, A_u and A_r × 1.5
    UNDERGROUND_RAIL = "underground_rail"  # rail rules, night investigation value 0.3 (rows 3–5)


RAIL_SOURCES = frozenset({Source.RAIL, Source.SURFACE_TRAM, Source.UNDERGROUND_RAIL})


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
    """Table 1 values in force after the rail rules [-]; ``a_o_is_criterion`` False for rail.

    ``investigate_above``: a night KB_FTi above it asks to investigate the cause (rail, 6.5.3.5);
    None where the standard sets no such value. ``rest_hours_weighted``: KB_FTr weights exposure in
    the rest hours (not for road and rail traffic).
    """
    a_u: float
    a_o: float
    a_r: float
    a_o_is_criterion: bool
    investigate_above: float | None = None
    rest_hours_weighted: bool = False


def limits(area: Area | str, period: str, source: Source | str = Source.SURFACE_TRAM) -> Limits:
    """A_u, A_o, A_r for ``area`` and ``period`` ("day" | "night") with the rules of ``source``."""
    area, source = Area(area), Source(source)
    if period not in REFERENCE_PERIOD_S:
        raise ValueError(f"period {period!r}: expected 'day' or 'night'")
    a_u, a_o, a_r = TABLE_1[(area, period)]
    if source is Source.SURFACE_TRAM:
        a_u = round(a_u * SURFACE_TRAM_FACTOR, RAISED_DECIMALS)
        a_r = round(a_r * SURFACE_TRAM_FACTOR, RAISED_DECIMALS)
    investigate = None
    if period == "night" and source in (Source.RAIL, Source.SURFACE_TRAM):
        investigate = RAIL_NIGHT_INVESTIGATE
    elif period == "night" and source is Source.UNDERGROUND_RAIL and area in (Area.MIXED, Area.RESIDENTIAL,
                                                                              Area.SPECIAL):
        investigate = UNDERGROUND_NIGHT_INVESTIGATE
    return Limits(a_u, a_o, a_r, a_o_is_criterion=source not in RAIL_SOURCES, investigate_above=investigate,
                  rest_hours_weighted=source is Source.GENERAL)


def as_printed(value: float, decimals: int) -> float:
    """``value`` written with ``decimals`` decimals, rounded half up as a hand rounds (0.155 → 0.16)."""
    return float(Decimal(repr(float(value))).quantize(Decimal(1).scaleb(-decimals), rounding=ROUND_HALF_UP))


def keeps_to(value: float, guide: float) -> bool:
    """``value`` <= ``guide`` compared at the guide value's printed precision (2 decimals; 3 for the
    ×1.5 tram values): Annex C example 4 writes KB_FTr 0.154 as 0.15, which keeps to A_r 0.15."""
    if not math.isfinite(value):
        return value <= guide   # NaN: False; -inf: True; inf: False
    decimals = GUIDE_DECIMALS if as_printed(guide, GUIDE_DECIMALS) == guide else RAISED_DECIMALS
    return as_printed(value, decimals) <= guide


def kb_ftm(cycle_maxima: Sequence[float]) -> float:
    """KB_FTm from the maxima KB_FTi of complete cycles [-]; NaN if there is none."""
    if len(cycle_maxima) == 0:
        return math.nan
    acc = sum((x * x if x > CYCLE_THRESHOLD else 0.0) for x in cycle_maxima)
    return math.sqrt(acc / len(cycle_maxima))


def kb_ftr(kb_ftm_values: Sequence[float], exposure_s: Sequence[float], period: str,
           in_rest_hours: Sequence[bool] | None = None) -> float:
    """KB_FTr = sqrt((1/T_r) Σ w_j T_e,j KB_FTm,j²) [-]; exposure times T_e,j in s.

    ``in_rest_hours``: one flag per stretch; a stretch in the rest hours counts with the weight
    REST_HOURS_WEIGHT (Formula 5). Pass flags only for sources whose ``Limits.rest_hours_weighted``
    is True; rest hours are hours of the day, so a flag at night is an error.
    """
    t_r = REFERENCE_PERIOD_S[period]
    if sum(exposure_s) > t_r * (1 + 1e-12):
        raise ValueError(f"exposure {sum(exposure_s)} s exceeds the {period} reference period {t_r} s")
    flags = list(in_rest_hours) if in_rest_hours is not None else [False] * len(exposure_s)
    if len(flags) != len(exposure_s):
        raise ValueError(f"in_rest_hours has {len(flags)} flags for {len(exposure_s)} stretches")
    if period == "night" and any(flags):
        raise ValueError("rest hours are hours of the day (DIN 4150-2 3.7.4); the night has none")
    return math.sqrt(sum((REST_HOURS_WEIGHT if r else 1.0) * t * k * k
                         for k, t, r in zip(kb_ftm_values, exposure_s, flags)) / t_r)


def in_rest_hours(hour: float, sunday_or_holiday: bool = False) -> bool:
    """Whether local time ``hour`` [h, 0–24] of a day falls in the rest hours (3.7.4): 06–07 and
    19–22 on working days, the whole day (06–22) on Sundays and holidays; never at night."""
    if not 6.0 <= hour < 22.0:
        return False
    return sunday_or_holiday or hour < 7.0 or hour >= 19.0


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
    investigate: bool = False    # night, rail: a KB_FTi above Limits.investigate_above
    notes: tuple = field(default=())
    within_uncertainty: bool = False  # met because KB_Fmax <= A_u (1 + MEASUREMENT_UNCERTAINTY)


def assess(kb_fmax: float, kb_ftr_value: float, lim: Limits, *, period: str = "day",
           cycle_maxima: Sequence[float] = (), uncertainty_rule: bool = True) -> Assessment:
    """The DIN 4150-2 (1999) procedure (6.2, Figure 2) for the largest axis.

    ``uncertainty_rule``: KB_Fmax above A_u by no more than the 15 % of 5.4 is met "as a rule"
    (Annex C example 3); False takes the stricter reading and goes on to A_o and A_r.
    """
    threshold = lim.investigate_above
    investigate = threshold is not None and period == "night" and any(x > threshold for x in cycle_maxima)
    if keeps_to(kb_fmax, lim.a_u):
        return Assessment("met", f"KB_Fmax {kb_fmax:.3f} <= A_u {lim.a_u:.3g}", lim, kb_fmax, kb_ftr_value,
                          investigate)
    # the product 0.4 × 1.15 is a hair below 0.46 in binary: compare with a relative tolerance
    if uncertainty_rule and kb_fmax <= lim.a_u * (1.0 + MEASUREMENT_UNCERTAINTY) * (1.0 + 1e-12):
        return Assessment("met", f"KB_Fmax {kb_fmax:.3f} exceeds A_u {lim.a_u:.3g} by no more than the "
                          f"{MEASUREMENT_UNCERTAINTY:.0%} measurement uncertainty (5.4): met as a rule",
                          lim, kb_fmax, kb_ftr_value, investigate, within_uncertainty=True)
    if lim.a_o_is_criterion and not keeps_to(kb_fmax, lim.a_o):
        return Assessment("not met", f"KB_Fmax {kb_fmax:.3f} > A_o {lim.a_o:.3g}", lim, kb_fmax, kb_ftr_value,
                          investigate)
    if math.isnan(kb_ftr_value):
        return Assessment("undetermined", f"KB_Fmax {kb_fmax:.3f} > A_u {lim.a_u:.3g} and KB_FTr unknown "
                          "(no complete 30 s cycle)", lim, kb_fmax, kb_ftr_value, investigate)
    if keeps_to(kb_ftr_value, lim.a_r):
        return Assessment("met", f"A_u < KB_Fmax and KB_FTr {kb_ftr_value:.3f} <= A_r {lim.a_r:.3g}", lim,
                          kb_fmax, kb_ftr_value, investigate)
    return Assessment("not met", f"A_u < KB_Fmax and KB_FTr {kb_ftr_value:.3f} > A_r {lim.a_r:.3g}", lim,
                      kb_fmax, kb_ftr_value, investigate)
