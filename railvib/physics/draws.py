"""Draws of a vehicle's and a track's assumed values from their provenance ranges.

One variable per ``provenance`` key of a vehicle or track file (railvib/physics/provenance.py),
so that one assumption moves every field it covers together (``wheelsets[*].mass_kg`` sets all
wheelsets' mass to the same draw); a ``range: [lo, hi]`` is drawn uniformly, a ``factor: [lo,
hi]`` log-uniformly (a factor 0.5–2 is as likely to halve as to double); sourced values are
exact. The Hertz constant (Zhai's, or the vehicle's own) is one more variable, × a factor in
:data:`HERTZ_FACTOR` drawn log-uniformly (assumed: K_H ∝ √R_e E*, and the effective radius of a
worn tread on a grooved rail's head is not known to better than a factor 2, which moves K_H by
±40 %). :func:`apply` sets the draws (unit numbers u ∈ (0, 1), one per variable) on a Vehicle and
a Track. Used by the prediction's interval (railvib.prediction.uncertainty) and by the simulated
world whose vehicles and track are drawn (railvib.world, ``traffic.draw_model``).
"""
from __future__ import annotations

import dataclasses
import re

from scipy import stats

from railvib.physics.contact import hertz_constant_zhai
from railvib.physics.track import Track
from railvib.physics.vehicle import Vehicle

#: the Hertz constant's factor range (assumed, see the module docstring), drawn log-uniformly
HERTZ_FACTOR = (0.7, 1.4)

#: what a person calls the inputs that a provenance key covers (the key itself otherwise)
LABELS = {
    "wheelsets[*].mass_kg": "unsprung mass",
    "wheelsets[*].resilient.tyre_mass_kg": "tyre mass",
    "wheelsets[*].resilient.stiffness_n_m": "resilient wheel stiffness",
    "wheelsets[*].resilient.damping_n_s_m": "resilient wheel damping",
    "suspensions[primary_*].stiffness_n_m": "primary suspension stiffness",
    "suspensions[primary_*].damping_n_s_m": "primary suspension damping",
    "suspensions[secondary_*].stiffness_n_m": "secondary suspension stiffness",
    "suspensions[secondary_*].damping_n_s_m": "secondary suspension damping",
    "bodies[car_*].mass_kg": "car body mass",
    "bodies[bogie_*].mass_kg": "bogie mass",
    "rail.bending_stiffness_n_m2": "rail bending stiffness",
    "support.pad_stiffness_n_m": "railpad stiffness",
    "support.pad_damping_n_s_m": "railpad damping",
    "support.sleeper_mass_kg": "sleeper mass",
    "support.ballast_stiffness_n_m": "ballast stiffness",
    "support.ballast_damping_n_s_m": "ballast damping",
    "foundation.mass_kg": "foundation mass",
    "foundation.stiffness_n_m": "foundation stiffness",
    "foundation.damping_n_s_m": "foundation damping",
    "foundation.coupling_stiffness_n_m": "foundation shear stiffness",
    "foundation.coupling_damping_n_s_m": "foundation shear damping",
}

#: a track file's field path → the Track attribute (a foundation field: "foundation.<attribute>")
TRACK_FIELDS = {
    "rail.bending_stiffness_n_m2": "rail_bending_stiffness_n_m2", "rail.mass_kg_m": "rail_mass_kg_m",
    "support.spacing_m": "sleeper_spacing_m", "support.pad_stiffness_n_m": "pad_stiffness_n_m",
    "support.pad_damping_n_s_m": "pad_damping_n_s_m", "support.sleeper_mass_kg": "sleeper_mass_kg",
    "support.ballast_stiffness_n_m": "ballast_stiffness_n_m", "support.ballast_damping_n_s_m": "ballast_damping_n_s_m",
    "support.rail_seat_half_spacing_m": "rail_seat_half_spacing_m",
    "support.sleeper_roll_inertia_kg_m2": "sleeper_roll_inertia_kg_m2",
    "margin_m": "margin_m", "absorbing_ends.length_m": "absorbing_length_m",
    "absorbing_ends.max_damping_rate_1_s": "absorbing_rate_1_s",
}


@dataclasses.dataclass(frozen=True)
class UncertainInput:
    """One drawn variable: ``kind`` vehicle | track | contact | speed | defect; ``key`` (the
    provenance key, or "hertz_constant", "speed", "height"); ``label``; ``fields``: ((path, low,
    high), ...) the fields it sets; ``scale`` "uniform" | "log" | "normal" (then low is the mean
    and high the standard deviation)."""
    kind: str
    key: str
    label: str
    fields: tuple
    scale: str

    def values(self, u: float) -> list[tuple[str, float]]:
        """(path, value) of every field at the unit draw u ∈ (0, 1)."""
        out = []
        for path, lo, hi in self.fields:
            if self.scale == "log" and lo > 0:
                out.append((path, lo * (hi / lo) ** u))
            elif self.scale == "normal":
                out.append((path, lo + hi * float(stats.norm.ppf(u))))
            else:
                out.append((path, lo + (hi - lo) * u))
        return out

    def as_dict(self) -> dict:
        return {"kind": self.kind, "key": self.key, "label": self.label, "scale": self.scale,
                "fields": [[p, lo, hi] for p, lo, hi in self.fields]}


def provenance_inputs(provenance: dict, kind: str) -> list[UncertainInput]:
    """One input per provenance key of the assumed values of a Vehicle or Track (``.provenance``):
    a ``factor:`` drawn log-uniformly, a ``range:`` uniformly."""
    by_key: dict = {}
    for path, p in provenance.items():
        if p.kind != "assumed" or p.low is None or p.high is None or p.high <= p.low:
            continue
        by_key.setdefault(p.key, (p.bound, []))[1].append((path, float(p.low), float(p.high)))
    return [UncertainInput(kind, key, LABELS.get(key, key), tuple(fields), "log" if bound == "factor" else "uniform")
            for key, (bound, fields) in by_key.items()]


def model_inputs(vehicle: Vehicle, track: Track) -> list[UncertainInput]:
    """The assumed inputs of a vehicle and a track, and the Hertz constant's factor."""
    out = provenance_inputs(vehicle.provenance, "vehicle") + provenance_inputs(track.provenance, "track")
    k_h = vehicle.hertz_constant_n_m1p5 or hertz_constant_zhai(vehicle.wheel_radius_m)
    out.append(UncertainInput("contact", "hertz_constant", "Hertz contact constant",
                              (("hertz_constant_n_m1p5", HERTZ_FACTOR[0] * k_h, HERTZ_FACTOR[1] * k_h),), "log"))
    return out


_ITEM = re.compile(r"^(\w+)\[([^\]]+)\]\.(.+)$")


def _set_vehicle(veh: Vehicle, path: str, value: float) -> Vehicle:
    m = _ITEM.match(path)
    if m is None:
        return dataclasses.replace(veh, **{path: value})
    group, name, attr = m.groups()
    items = list(getattr(veh, group))
    idx = next((i for i, it in enumerate(items) if it.name == name), None)
    if idx is None:
        idx = int(name)
    it = items[idx]
    if "." in attr:  # wheelsets[ws1].resilient.stiffness_n_m
        sub, a = attr.split(".", 1)
        it = dataclasses.replace(it, **{sub: dataclasses.replace(getattr(it, sub), **{a: value})})
    else:
        it = dataclasses.replace(it, **{attr: value})
    items[idx] = it
    return dataclasses.replace(veh, **{group: tuple(items)})


def _set_track(trk: Track, path: str, value: float) -> Track:
    if path.startswith("foundation."):
        return dataclasses.replace(trk, foundation=dataclasses.replace(trk.foundation, **{path[11:]: value}))
    if path not in TRACK_FIELDS:
        raise KeyError(f"track field {path!r} has no Track attribute (uncertainty.TRACK_FIELDS)")
    return dataclasses.replace(trk, **{TRACK_FIELDS[path]: value})


def apply(vehicle: Vehicle, track: Track, inputs, u) -> tuple[Vehicle, Track, dict]:
    """(vehicle, track, {"speed": ..., "height": ...}) with every input at its unit draw u[k]."""
    other = {}
    for inp, uk in zip(inputs, u):
        for path, value in inp.values(float(uk)):
            if inp.kind == "vehicle" or inp.kind == "contact":
                vehicle = _set_vehicle(vehicle, path, value)
            elif inp.kind == "track":
                track = _set_track(track, path, value)
            else:
                other[inp.kind] = value
    return vehicle, track, other
