"""A measurement site (config/sites/*.yaml): the defect, the receivers, their transfer mobilities.

    site: tram_line_4_joint_12
    din4150_3_line: 2
    defect: {id: J12, type: pulse, height_mm: 1.0, length_mm: 5.0}   # or {file: ../defects/line4.yaml, id: J12}
    mobility_file: j12_mobility.npz        # from railvib mobility (receivers named <sensor>/<axis>)
    # or, from a drop test on each rail (each rail's force through its own mobility):
    # mobility_files: {left: j12_left.npz, right: j12_right.npz}
    receivers:
      - {sensor_id: geo_found, axis: z, location: foundation}
"""
from __future__ import annotations

import pathlib
import dataclasses
from dataclasses import dataclass

from railvib.config import ConfigError, Fields, load_yaml
from railvib.prediction.mobility import Mobility, load_mobility


@dataclass(frozen=True)
class Receiver:
    sensor_id: str
    axis: str
    location: str

    @property
    def name(self) -> str:
        return f"{self.sensor_id}/{self.axis}"


@dataclass
class Site:
    path: str
    name: str
    line: int
    defect: dict
    mobility: Mobility
    receivers: tuple
    rail_mobilities: object = None   # RailMobilities when the site has a drop test on each rail

    @property
    def prediction_mobility(self):
        """What the prediction multiplies: the rails' pair if measured, else the one mobility."""
        return self.rail_mobilities if self.rail_mobilities is not None else self.mobility

    def mobility_rows(self) -> list[int]:
        return [self.mobility.receivers.index(r.name) for r in self.receivers]


def plain_receiver(rec, names) -> str | None:
    """The mobility receiver named by the sensor alone (a drop test's plain column ``geo``) that a
    site's vertical receiver ``geo/z`` stands for, or None. A record's plain column ``geo`` is the
    vertical axis ``geo/z`` (railvib.io.tabular), so the two meet only through this rule (as in
    railvib.prediction.observations)."""
    return rec.sensor_id if rec.axis == "z" and rec.sensor_id in names and "/" not in rec.sensor_id else None


def _renamed(mob, old: str, new: str):
    return dataclasses.replace(mob, receivers=[new if n == old else n for n in mob.receivers])


def load_site(path) -> Site:
    path = pathlib.Path(path)
    f = Fields(load_yaml(path), path)
    f.reject_unknown(("site", "description", "din4150_3_line", "defect", "mobility_file", "mobility_files", "receivers"))
    d = f.mapping("defect")
    if d.has("file"):  # a defect of the line's defects file: {file: ../defects/x.yaml, id: J12}
        d.reject_unknown(("file", "id"))
        from railvib.physics.defects import load_defects
        df = pathlib.Path(d.string("file"))
        table = load_defects(df if df.is_absolute() else path.parent / df)
        did = d.string("id")
        if did not in table:
            raise ConfigError(path, d.name("id"), f"an id of {df} ({', '.join(table)})", did, has_got=True)
        dd, pos = table[did]
        defect = {"id": did, "type": dd.kind, "height_m": dd.height_m, "length_m": dd.length_m, "position_m": pos,
                  "rails": getattr(dd, "rails", "both")}
    else:
        from railvib.physics.defects import DEFECT_RAILS
        d.reject_unknown(("id", "type", "height_mm", "length_mm", "position_m", "rails"))
        defect = {"id": d.string("id", ""), "type": d.string("type"),
                  "height_m": d.number("height_mm", positive=True) * 1e-3,
                  "length_m": d.number("length_mm", 5.0, positive=True) * 1e-3, "position_m": d.number("position_m", 0.0),
                  "rails": d.string("rails", "both", choices=DEFECT_RAILS)}
    def load(field, name):
        mf = pathlib.Path(name)
        mf = mf if mf.is_absolute() else path.parent / mf
        try:
            return mf, load_mobility(mf)
        except ValueError as exc:
            raise ConfigError(path, field, f"a mobility file written by railvib mobility ({exc})") from None

    pair = None
    if f.has("mobility_files"):
        if f.has("mobility_file"):
            raise ConfigError(path, "mobility_files", "mobility_file or mobility_files, not both", "both", has_got=True)
        mfs = f.mapping("mobility_files")
        mfs.reject_unknown(("left", "right"))
        mf, mob = load(mfs.name("left"), mfs.string("left"))
        _, right = load(mfs.name("right"), mfs.string("right"))
        from railvib.prediction.predict import RailMobilities
        try:
            pair = RailMobilities(mob, right)
        except ValueError as exc:
            raise ConfigError(path, "mobility_files", "two mobilities with the same receivers", str(exc),
                              has_got=True) from None
    else:
        mf, mob = load("mobility_file", f.string("mobility_file"))
    receivers = []
    for r in f.items("receivers"):
        r.reject_unknown(("sensor_id", "axis", "location"))
        rec = Receiver(r.string("sensor_id"), r.string("axis"),
                       r.string("location", "foundation", choices=("foundation", "top_floor", "floor_slab")))
        if rec.name not in mob.receivers:
            plain = plain_receiver(rec, mob.receivers)
            if plain is None:
                raise ConfigError(path, r.name("sensor_id"), f"a receiver of {mf.name} ({', '.join(mob.receivers)})",
                                  rec.name, has_got=True)
            # the drop test's plain column 'geo' is the vertical axis a record's plain 'geo' becomes: 'geo/z'
            mob = _renamed(mob, plain, rec.name)
            if pair is not None:
                from railvib.prediction.predict import RailMobilities
                pair = RailMobilities(_renamed(pair.left, plain, rec.name), _renamed(pair.right, plain, rec.name))
        receivers.append(rec)
    return Site(str(path), f.string("site"), f.integer("din4150_3_line", 2), defect, mob, tuple(receivers), pair)
