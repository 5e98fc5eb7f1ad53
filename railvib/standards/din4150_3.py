"""DIN 4150-3: effects of vibration on structures — guideline values of the peak velocity.

Short-term vibration, Table 1 (mm/s). Foundation: piecewise linear on a linear frequency axis
between the corner frequencies 1, 10, 50 and 100 Hz; below 1 Hz the 1 Hz value (the table starts
at 1 Hz), above 100 Hz the 100 Hz value. Top floor, horizontal: one value for all frequencies.
Floor slabs, vertical (clause 5.2): 20 mm/s for every line; for line 3 the standard notes that the
value may have to be lowered (:data:`FLOOR_SLAB_LINE_3_NOTE`, carried into every verdict). Long-term
vibration (Table 3): top floor horizontal only, 10 / 5 / 2.5 mm/s. The 1999 edition prints no
long-term value at the foundation or for floor slabs; both are refused.
The assessed value is the largest single-component peak at that component's dominant frequency.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType

import numpy as np


class Location(str, Enum):
    FOUNDATION = "foundation"
    TOP_FLOOR = "top_floor"     # horizontal, highest floor
    FLOOR_SLAB = "floor_slab"   # vertical, floor slabs


class Duration(str, Enum):
    SHORT_TERM = "short_term"
    LONG_TERM = "long_term"


CORNER_FREQUENCIES_HZ = (1.0, 10.0, 50.0, 100.0)
#: Table 1, foundation, short-term: guideline value [mm/s] at CORNER_FREQUENCIES_HZ, by building line.
FOUNDATION_MM_S = MappingProxyType({1: (20.0, 20.0, 40.0, 50.0),
                                    2: (5.0, 5.0, 15.0, 20.0),
                                    3: (3.0, 3.0, 8.0, 10.0)})
#: Table 1, top floor horizontal, short-term [mm/s], all frequencies.
TOP_FLOOR_MM_S = MappingProxyType({1: 40.0, 2: 15.0, 3: 8.0})
#: Floor slabs, vertical, short-term [mm/s], all lines.
FLOOR_SLAB_MM_S = 20.0
#: Table 3, long-term, top floor horizontal [mm/s].
LONG_TERM_TOP_FLOOR_MM_S = MappingProxyType({1: 10.0, 2: 5.0, 3: 2.5})
#: What DIN 4150-3 says beside the floor-slab value for line 3 buildings.
FLOOR_SLAB_LINE_3_NOTE = ("floor slab, line 3: DIN 4150-3 5.2 notes that the 20 mm/s may have to be "
                          "lowered for sensitive buildings")

LINE_NAMES = MappingProxyType({1: "commercial / industrial", 2: "dwellings", 3: "sensitive / listed"})


def guideline_mm_s(frequency_hz: float, line: int = 2, location: Location | str = Location.FOUNDATION,
                   duration: Duration | str = Duration.SHORT_TERM) -> float:
    """Guideline value [mm/s] at the dominant ``frequency_hz`` [Hz]."""
    location, duration = Location(location), Duration(duration)
    if line not in FOUNDATION_MM_S:
        raise ValueError(f"building line {line!r}: expected 1, 2 or 3")
    if duration is Duration.LONG_TERM:
        if location is Location.TOP_FLOOR:
            return LONG_TERM_TOP_FLOOR_MM_S[line]
        raise ValueError(f"DIN 4150-3 (1999) gives no long-term guideline value at the {location.value.replace('_', ' ')} "
                         "(Table 3: top floor, horizontal, only); use location top_floor")
    if location is Location.TOP_FLOOR:
        return TOP_FLOOR_MM_S[line]
    if location is Location.FLOOR_SLAB:
        return FLOOR_SLAB_MM_S
    if not np.isfinite(frequency_hz):
        raise ValueError(f"dominant frequency {frequency_hz}: expected a finite frequency in Hz")
    return float(np.interp(frequency_hz, CORNER_FREQUENCIES_HZ, FOUNDATION_MM_S[line]))


def describe(line: int, location: Location | str, duration: Duration | str) -> str:
    """Class text used in messages, e.g. 'line 2, foundation, short-term'."""
    return f"line {line}, {Location(location).value.replace('_', ' ')}, {Duration(duration).value.replace('_', '-')}"


@dataclass(frozen=True)
class Verdict:
    limit_mm_s: float
    utilisation: float   # PPV / limit [-]
    verdict: str         # "below" | "exceeded"
    notes: tuple = ()    # what the standard says beside the value (e.g. FLOOR_SLAB_LINE_3_NOTE)


def assess(ppv_mm_s: float, frequency_hz: float, line: int = 2, location=Location.FOUNDATION,
           duration=Duration.SHORT_TERM) -> Verdict:
    """Compare a single-component PPV [mm/s] at its dominant frequency with the guideline."""
    limit = guideline_mm_s(frequency_hz, line, location, duration)
    util = ppv_mm_s / limit
    notes = (FLOOR_SLAB_LINE_3_NOTE,) if Location(location) is Location.FLOOR_SLAB and line == 3 else ()
    return Verdict(limit, util, "exceeded" if util > 1.0 else "below", notes)
