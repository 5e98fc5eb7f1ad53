"""The world's traffic: a timetable of passages and the true wheel/rail forces of each one.

Every random draw comes from a numpy Generator seeded by (world seed, stream), in timetable order,
so a world is the same for the same seed however it is read. Per passage, in this order: the vehicle
(by its share), the payload (uniform in its range, added to the car bodies), the speed (uniform in
the range) and the interval to the next passage (uniform in the range). The track irregularity is one
fixed realisation per world (the same rail for every passage).

Forces: :func:`railvib.physics.simulate_passage` of the loaded vehicle over the true defect with the
world's irregularity, starting far enough before the defect that the leading wheel enters the
modelled stretch of track from outside it, and running until the last wheel has left it.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from railvib.world.config import WorldConfig

#: random streams (the second entry of each Generator's seed)
STREAM_TIMETABLE, STREAM_TRACK, STREAM_MICROTREMOR, STREAM_WARMUP, STREAM_ROAD, STREAM_SELF_NOISE, STREAM_DROP = \
    1, 2, 3, 4, 5, 6, 7
STREAM_MODEL = 8


@dataclasses.dataclass(frozen=True)
class Passage:
    """One passage: index, the time its leading wheelset reaches the defect [s after the world's
    start], vehicle (config name), payload [kg], speed [m/s]."""
    index: int
    t_impact_s: float
    vehicle: str
    payload_kg: float
    speed_m_s: float


class Timetable:
    """Passages in time order, drawn lazily."""

    def __init__(self, cfg: WorldConfig, seed: int):
        self.cfg = cfg
        self._rng = np.random.default_rng([seed, STREAM_TIMETABLE])
        self._share = np.array([v.share for v in cfg.vehicles]) / sum(v.share for v in cfg.vehicles)
        self._next_t = cfg.first_passage_s
        self.passages: list[Passage] = []

    def _draw(self):
        cfg, rng = self.cfg, self._rng
        k = int(rng.choice(len(cfg.vehicles), p=self._share))
        mix = cfg.vehicles[k]
        payload = float(rng.uniform(*mix.payload_kg))
        speed = float(rng.uniform(*cfg.speed_m_s))
        p = Passage(len(self.passages), self._next_t, mix.vehicle, payload, speed)
        self.passages.append(p)
        self._next_t += float(rng.uniform(*cfg.interval_s))

    def until(self, t_s: float) -> list[Passage]:
        """Every passage with t_impact_s <= t_s [s after the start] (drawing as needed)."""
        while self._next_t <= t_s:
            self._draw()
        return self.passages


def loaded_vehicle(name, payload_kg: float):
    """The vehicle (a name, a path or a Vehicle) with ``payload_kg`` [kg] added to its car bodies (the
    bodies that do not sit on a wheelset's suspension), in proportion to their masses; pitch inertias
    scale with the mass."""
    from railvib.physics import Vehicle, load_vehicle
    veh = name if isinstance(name, Vehicle) else load_vehicle(name)
    if payload_kg <= 0:
        return veh
    wheelsets = {w.name for w in veh.wheelsets}
    bogies = {s.upper for s in veh.suspensions if s.lower in wheelsets}
    cars = [b for b in veh.bodies if b.name not in bogies] or list(veh.bodies)
    total = sum(b.mass_kg for b in cars)
    bodies = []
    for b in veh.bodies:
        if b in cars:
            k = 1 + payload_kg / total
            b = dataclasses.replace(b, mass_kg=b.mass_kg * k, pitch_inertia_kg_m2=b.pitch_inertia_kg_m2 * k)
        bodies.append(b)
    return dataclasses.replace(veh, bodies=tuple(bodies), name=f"{veh.name}+{payload_kg / 1e3:.2f}t")


def physics_defect(cfg: WorldConfig):
    """The railvib.physics Defect of the world's true defect (on both rails of the symmetric model)."""
    from railvib.physics import Defect
    d = cfg.defect
    return Defect(d.kind, d.height_m, d.length_m)


def drawn_model(cfg: WorldConfig, passage: Passage, seed: int):
    """(vehicle, track, {provenance key: value}) of a passage: the shipped ones, or with
    ``traffic.draw_model`` every assumed value drawn from its provenance range (railvib.physics
    .draws, one draw per passage: its own tram on its own stretch of track, so that passages are
    independent trials of the prediction's interval)."""
    from railvib.physics import load_track, load_vehicle
    from railvib.physics.draws import apply, model_inputs
    veh, trk = load_vehicle(passage.vehicle), load_track(cfg.track)
    if not cfg.draw_model:
        return veh, trk, {}
    inputs = model_inputs(veh, trk)
    u = np.random.default_rng([seed, STREAM_MODEL, passage.index]).random(len(inputs))
    veh, trk, _ = apply(veh, trk, inputs, u)
    values = {f"{i.kind}:{i.key}": i.values(float(x))[0][1] for i, x in zip(inputs, u)}
    return veh, trk, values


def simulate(cfg: WorldConfig, passage: Passage, seed: int, *, with_defect: bool = True):
    """The PassageResult of ``passage`` (see the module docstring); ``with_defect`` False: plain track
    (the rail without the defect when the world's defect is on one rail only)."""
    from railvib.physics import simulate_passage
    v = passage.speed_m_s
    reach = cfg.source_half_length_m + 1.0
    lead = reach / v
    irr = cfg.irregularity_class
    kw = {}
    if irr is not None:
        # one rail profile for the whole world; the coarse steps away from the defect keep a passage
        # cheap (the irregularity's shortest wavelength, 1 m, still spans > 20 rolling steps at 100 km/h)
        kw = dict(irregularity_class=irr, rng=np.random.default_rng([seed, STREAM_TRACK]), coarse_factor=16)
    defect = physics_defect(cfg) if with_defect else None
    veh, trk, _ = drawn_model(cfg, passage, seed)
    if cfg.force_model == "green":
        from railvib.physics.defects import aar_irregularity
        from railvib.world.green_forces import green_passage
        profile = None
        if irr is not None:  # the same rail as railvib.physics draws (the profile is a function of x)
            profile = lambda x: aar_irregularity(x, irr, np.random.default_rng([seed, STREAM_TRACK]))  # noqa: E731
        return green_passage(loaded_vehicle(veh, passage.payload_kg), trk, defect, v, lead_in_s=lead, run_out_s=lead,
                             irregularity=profile)
    return simulate_passage(loaded_vehicle(veh, passage.payload_kg), trk, defect, v,
                            lead_in_s=lead, run_out_s=lead, **kw)


def rail_forces(cfg: WorldConfig, passage: Passage, seed: int):
    """(result, {rail: force rows [N] (n_rows, n)}) with rail 0 the near rail, 1 the far one.

    A defect on both rails: the symmetric model's force of each row acts on both rails
    (PassageResult.contacts_per_row = 2). On one rail only: the physics models a defect on both rails,
    so the defect rail gets the rows of a run over the defect and the other rail those of a run on plain
    track (same vehicle, speed and irregularity) — an approximation until the physics carries the
    one-rail defect itself."""
    res = simulate(cfg, passage, seed)
    rows = np.asarray(res.force_n, dtype=float)
    if getattr(res, "contacts_per_row", 2) != 2:
        raise NotImplementedError("railvib.world expects the symmetric model's rows (contacts_per_row = 2)")
    rails = cfg.defect.rails
    if rails == "both":
        return res, {0: rows, 1: rows}
    plain = simulate(cfg, passage, seed, with_defect=False)
    n = min(rows.shape[1], plain.force_n.shape[1])
    other = np.asarray(plain.force_n, dtype=float)[:, :n]
    hit = 0 if rails == "near" else 1
    return res, {hit: rows[:, :n], 1 - hit: other}
