"""Where each number of a vehicle or track file comes from: its ``provenance`` section.

A shipped vehicle or track YAML ends with a mapping from its numeric fields to their source,
or to the assumption and the plausible range a value was taken from::

    provenance:
      wheel_radius_m: {source: "de.wikipedia 'STIB/MIVB T2000': Treibraddurchmesser 640 mm"}
      wheelsets[*].mass_kg: {assumed: "wheel centres with the hub-motor share", range: [500.0, 1100.0]}
      bodies[bogie_*].pitch_inertia_kg_m2: {assumed: "radius of gyration 0.75 m", factor: [0.5, 2.0]}

Keys are the fields' paths, list items named by their ``name`` (``bodies[car_A].mass_kg``) or
their index, with the wildcards ``*`` (any text) and ``?`` (one character); the first key that
matches a field wins, in the file's order. An entry is ``source: TEXT`` (a paper, table, figure or data sheet; a
derivation from sourced values says so) or ``assumed: TEXT`` with ``range: [low, high]`` (in the
field's unit) or ``factor: [low, high]`` (times the value). A range must hold the value. The
ranges are what the prediction's interval draws from.

``check`` validates a section against the file's numbers (ConfigError naming the file and the
provenance key); ``missing`` lists the numbers that no entry covers (the shipped files have none:
tests/test_physics_provenance.py).
"""
from __future__ import annotations

import dataclasses
import math
import re

from railvib.config import ConfigError


@dataclasses.dataclass(frozen=True)
class Provenance:
    """The origin of one number: ``kind`` "source" or "assumed", ``text``, and for an assumed
    value its plausible range [low, high] in the field's unit (None for a sourced one)."""
    kind: str
    text: str
    low: float | None = None
    high: float | None = None
    key: str = ""
    bound: str = ""   # how an assumed range was given: "range" (drawn uniformly) or "factor" (log-uniformly)


def numeric_fields(data: dict, prefix: str = "") -> dict[str, float]:
    """Every number of a YAML mapping by its path (list items by their name when they have one),
    the ``provenance`` section and booleans excluded."""
    out: dict[str, float] = {}
    for k, v in data.items():
        if not prefix and k == "provenance":
            continue
        path = f"{prefix}{k}"
        if isinstance(v, bool):
            continue
        if isinstance(v, (int, float)):
            out[path] = float(v)
        elif isinstance(v, dict):
            out.update(numeric_fields(v, path + "."))
        elif isinstance(v, list):
            for i, item in enumerate(v):
                label = item.get("name", i) if isinstance(item, dict) else i
                if isinstance(item, dict):
                    out.update(numeric_fields(item, f"{path}[{label}]."))
                elif isinstance(item, (int, float)) and not isinstance(item, bool):
                    out[f"{path}[{label}]"] = float(item)
    return out


def _entries(data: dict, path) -> list[tuple[str, dict]]:
    sec = data.get("provenance")
    if sec is None:
        return []
    if not isinstance(sec, dict):
        raise ConfigError(path, "provenance", "a mapping from field paths to {source: ...} or {assumed: ..., range: [lo, hi]}",
                          type(sec).__name__, has_got=True)
    return [(str(k), v) for k, v in sec.items()]


def check(data: dict, path) -> dict[str, Provenance]:
    """The provenance of every number of a file's data that its section covers (path → entry);
    ConfigError for a malformed entry, an entry that matches no number, or a value outside its
    range."""
    fields = numeric_fields(data)
    out: dict[str, Provenance] = {}
    for key, entry in _entries(data, path):
        where = f"provenance.{key}"
        if not isinstance(entry, dict):
            raise ConfigError(path, where, "{source: TEXT} or {assumed: TEXT, range: [lo, hi] | factor: [lo, hi]}",
                              entry, has_got=True)
        unknown = set(entry) - {"source", "assumed", "range", "factor"}
        if unknown:
            raise ConfigError(path, f"{where}.{sorted(unknown)[0]}", "one of source, assumed, range, factor")
        kinds = [k for k in ("source", "assumed") if k in entry]
        if len(kinds) != 1 or not isinstance(entry[kinds[0]], str) or not entry[kinds[0]].strip():
            raise ConfigError(path, where, "exactly one of source: TEXT or assumed: TEXT")
        kind = kinds[0]
        bounds = [k for k in ("range", "factor") if k in entry]
        if kind == "source" and bounds:
            raise ConfigError(path, f"{where}.{bounds[0]}", "no range for a sourced value (mark it assumed)")
        if kind == "assumed":
            if len(bounds) != 1:
                raise ConfigError(path, where, "an assumed value with its plausible range: range: [lo, hi] or factor: [lo, hi]")
            b = entry[bounds[0]]
            if (not isinstance(b, list) or len(b) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                                     and math.isfinite(x) for x in b) or b[0] > b[1]):
                raise ConfigError(path, f"{where}.{bounds[0]}", "[low, high], two finite numbers, low <= high", b,
                                  has_got=True)
        pattern = _pattern(key)
        matched = [f for f in fields if pattern.fullmatch(f)]
        if not matched:
            raise ConfigError(path, where, "a path (or pattern) of a number in this file")
        for f in matched:
            if f in out:
                continue  # an earlier key covers it
            value = fields[f]
            lo = hi = None
            if kind == "assumed":
                b = entry[bounds[0]]
                lo, hi = (float(b[0]), float(b[1])) if bounds[0] == "range" else (b[0] * value, b[1] * value)
                lo, hi = min(lo, hi), max(lo, hi)
                if not lo <= value <= hi:
                    raise ConfigError(path, where, f"a range that holds the value of {f} ({value:g})", [lo, hi],
                                      has_got=True)
            out[f] = Provenance(kind, entry[kind].strip(), lo, hi, key, bounds[0] if kind == "assumed" else "")
    return out


def _pattern(key: str) -> re.Pattern:
    """A provenance key as a regular expression: ``*`` any text, ``?`` one character, every
    other character (the brackets of list items included) literal."""
    return re.compile("".join(".*" if c == "*" else "." if c == "?" else re.escape(c) for c in key))


def missing(data: dict, path) -> list[str]:
    """The numbers of a file that its provenance section does not cover."""
    covered = check(data, path)
    return [f for f in numeric_fields(data) if f not in covered]
