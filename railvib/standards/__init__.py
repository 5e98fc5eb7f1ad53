"""Vibration standards as data tables plus the small functions that read them.

- :mod:`din45669_1` — the measuring chain: band limitation and KB frequency weighting.
- :mod:`din4150_2`  — people in buildings: KB_F(t), KB_FTm, KB_FTr, Table 1, the procedure.
- :mod:`din4150_3`  — effects on structures: guideline values of PPV by line, location, duration.
- :mod:`fta`        — US FTA velocity level VdB and its criteria.

Sources: shared/notes/standards.md (secondary sources: published extracts, seed 000 eq. 10–11).
Where a value is marked UNVERIFIED it is configurable and reported as such.
"""
