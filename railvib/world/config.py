"""The world file (config/worlds/*.yaml), validated on load: every error names the file and the field.

A world is everything the predictor is NOT told: the line (track model, the true defect, a random
irregularity), the traffic (vehicles, payloads, speeds, timetable), the ground and building transfer
to the receivers, the noise and the instrument chain, and the virtual drop-weight test. The shipped
example is config/worlds/tram_line_seed.yaml; its comments give the reason for every value.

Units in the file are SI except where the field name says otherwise (``height_mm``, ``speed_kmh``,
``payload_t``); inside the code everything is SI (m, s, N, kg, m/s, V).
"""
from __future__ import annotations

import dataclasses
import math
import pathlib

from railvib.config import CONFIG_DIR, ConfigError, Fields, available, config_path, load_yaml

AXES = ("x", "y", "z")                       # x along the track (direction of travel), y away from it, z up
LOCATIONS = ("ground", "foundation", "top_floor")
RAILS = ("both", "near", "far")              # near: the rail at y = +gauge/2 (the receivers' side)
SLEEPER_LENGTH_M = 2.5                       # the sleepers' footprint on the ground (ground.py)


@dataclasses.dataclass(frozen=True)
class DefectTruth:
    """The true defect: DEFECT_TYPES ``kind``, height [m], length [m], rails, position x [m]."""
    kind: str
    height_m: float
    length_m: float
    rails: str
    x_m: float


@dataclasses.dataclass(frozen=True)
class VehicleMix:
    """One vehicle of the traffic: ``vehicle`` (config/vehicles name or path), relative share,
    passenger payload range [kg] added to the car bodies."""
    vehicle: str
    share: float
    payload_kg: tuple


@dataclasses.dataclass(frozen=True)
class Receiver:
    """A measuring point: id, along-track x [m], distance y [m] from the track centreline, location, axes."""
    id: str
    x_m: float
    y_m: float
    location: str
    axes: tuple


@dataclasses.dataclass(frozen=True)
class Mode:
    """A resonance: frequency [Hz], damping ratio [-]."""
    frequency_hz: float
    damping: float


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    path: str
    name: str
    description: str
    sample_rate_hz: float
    start_epoch_s: float
    truth_log: bool
    # line
    track: str
    gauge_m: float
    defect: DefectTruth
    irregularity_class: int | None
    # traffic
    vehicles: tuple
    speed_m_s: tuple
    interval_s: tuple
    first_passage_s: float
    # ground
    shear_wave_speed_m_s: float
    poisson_ratio: float
    density_kg_m3: float
    material_damping_ratio: float
    rayleigh_amplitude: float
    horizontal_ratio: float
    layer_thickness_m: float
    layer_damping_vertical: float
    layer_damping_horizontal: float
    track_filter: Mode
    rail_spread_m: float
    footprint_eccentricity: float
    source_half_length_m: float
    entry_taper_m: float
    impulse_tail_s: float
    # building
    foundation_corner_hz: float
    floor_vertical: Mode
    floor_horizontal: Mode
    receivers: tuple
    # noise
    microtremor_rms_m_s: float
    microtremor_band_hz: tuple
    microtremor_corners_hz: tuple
    road_rate_per_hour: float
    road_peak_m_s: tuple
    road_band_hz: tuple
    road_duration_s: tuple
    road_y_m: float
    road_reference_distance_m: float
    self_noise_v_rms: float
    # instrument
    natural_frequency_hz: float
    damping: float
    sensitivity_v_per_m_s: float
    adc_bits: int
    full_scale_v: float
    # drop-weight test
    drop: dict

    @property
    def channels(self) -> list[str]:
        """Every channel of the world, ``<receiver>/<axis>``."""
        return [f"{r.id}/{a}" for r in self.receivers for a in r.axes]

    @property
    def volts_per_count(self) -> float:
        """ADC step [V]: full scale / 2^(bits − 1)."""
        return self.full_scale_v / 2 ** (self.adc_bits - 1)

    @property
    def full_scale_counts(self) -> int:
        """Largest positive ADC code."""
        return 2 ** (self.adc_bits - 1) - 1

    @property
    def rayleigh_speed_m_s(self) -> float:
        """c_R [m/s] from c_s and ν (Viktorov's approximation c_R/c_s = (0.862 + 1.14ν)/(1 + ν))."""
        nu = self.poisson_ratio
        return self.shear_wave_speed_m_s * (0.862 + 1.14 * nu) / (1 + nu)

    @property
    def p_wave_speed_m_s(self) -> float:
        """c_p [m/s] = c_s √(2(1 − ν)/(1 − 2ν))."""
        nu = self.poisson_ratio
        return self.shear_wave_speed_m_s * math.sqrt(2 * (1 - nu) / (1 - 2 * nu))

    @property
    def layer_resonance_hz(self) -> tuple[float, float]:
        """Quarter-wavelength resonances of the surface layer (vertical c_p/4H, horizontal c_s/4H) [Hz]."""
        return self.p_wave_speed_m_s / (4 * self.layer_thickness_m), \
            self.shear_wave_speed_m_s / (4 * self.layer_thickness_m)
    # each passage's vehicle and track drawn from their provenance ranges (railvib.physics.draws)
    draw_model: bool = False
    # the wheel/rail forces: "physics" (railvib.physics, the predictor's model) or "green" (the
    # moving Green's function on the analytic track, railvib.world.green_forces: a model of its own)
    force_model: str = "physics"


def _range(f: Fields, key, default=None, *, positive=False, nonnegative=False, scale=1.0) -> tuple:
    """A [lo, hi] pair (lo <= hi), or one number meaning lo = hi."""
    v = f.raw(key, default)
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v, v]
    if not (isinstance(v, list) and len(v) == 2):
        raise ConfigError(f.path, f.name(key), "a [low, high] pair of numbers", v, has_got=True)
    pair = Fields({"lo": v[0], "hi": v[1]}, f.path, f.name(key))
    lo = pair.number("lo", positive=positive, nonnegative=nonnegative)
    hi = pair.number("hi", positive=positive, nonnegative=nonnegative)
    if hi < lo:
        raise ConfigError(f.path, f.name(key), "a [low, high] pair with low <= high", v, has_got=True)
    return lo * scale, hi * scale


def _mode(f: Fields) -> Mode:
    f.reject_unknown(("frequency_hz", "damping"))
    return Mode(f.number("frequency_hz", positive=True), f.number("damping", positive=True, maximum=1.0))


def resolve_world_path(value, base_dir=None) -> pathlib.Path:
    """A world reference → its file: an absolute path; a relative one (tried against ``base_dir``,
    the working directory, the repository); or a bare name in config/worlds/ (``tram_line_seed``).
    The last candidate is returned when none exists (its load names it)."""
    p = pathlib.Path(value)
    if p.is_absolute():
        return p
    cands = ([pathlib.Path(base_dir) / p] if base_dir else []) + [pathlib.Path.cwd() / p, CONFIG_DIR.parent / p]
    if len(p.parts) == 1 and p.suffix not in (".yaml", ".yml"):
        cands.append(CONFIG_DIR / "worlds" / f"{value}.yaml")
    for c in cands:
        if c.is_file():
            return c.resolve()
    return cands[-1]


_TOP = ("name", "description", "sample_rate_hz", "start_epoch_s", "truth_log", "line", "traffic", "ground",
        "building", "receivers", "noise", "instrument", "drop_test")


FORCE_MODELS = ("physics", "green")


def load_world(path) -> WorldConfig:
    """Read and validate a world file; ConfigError naming the file and the field."""
    from railvib.physics import DEFECT_TYPES, load_track, load_vehicle
    path = pathlib.Path(path)
    top = Fields(load_yaml(path), path)
    top.reject_unknown(_TOP)
    fs = top.number("sample_rate_hz", 1024.0, minimum=200.0, maximum=20000.0)

    line = top.mapping("line")
    line.reject_unknown(("track", "gauge_m", "defect", "irregularity_class", "force_model"))
    track = line.string("track")
    if not config_path("tracks", track).is_file():
        raise ConfigError(path, line.name("track"), "a track in config/tracks (" + ", ".join(available("tracks"))
                          + ") or a track file", track, has_got=True)
    load_track(track)              # a bad track file: its own ConfigError
    d = line.mapping("defect")
    d.reject_unknown(("type", "height_mm", "length_mm", "rails", "x_m"))
    defect = DefectTruth(d.string("type", choices=[k for k in DEFECT_TYPES if k != "none"]),
                         d.number("height_mm", positive=True, maximum=50.0) * 1e-3,
                         d.number("length_mm", 5.0, positive=True) * 1e-3,
                         d.string("rails", "both", choices=RAILS), d.number("x_m", 0.0))
    irr = line.raw("irregularity_class", None)
    if irr is not None:
        irr = line.integer("irregularity_class")
        if not 1 <= irr <= 6:
            raise ConfigError(path, line.name("irregularity_class"), "an AAR class 1..6 or null", irr, has_got=True)

    tr = top.mapping("traffic")
    tr.reject_unknown(("vehicles", "speed_kmh", "interval_s", "first_passage_s", "draw_model"))
    mix = []
    for v in tr.items("vehicles"):
        v.reject_unknown(("vehicle", "share", "payload_t"))
        name = v.string("vehicle")
        if not config_path("vehicles", name).is_file():
            raise ConfigError(path, v.name("vehicle"), "a vehicle in config/vehicles ("
                              + ", ".join(available("vehicles")) + ") or a vehicle file", name, has_got=True)
        load_vehicle(name)             # a bad vehicle file: its own ConfigError
        mix.append(VehicleMix(name, v.number("share", 1.0, positive=True),
                              _range(v, "payload_t", [0.0, 0.0], nonnegative=True, scale=1e3)))
    if not mix:
        raise ConfigError(path, tr.name("vehicles"), "at least one vehicle")
    speed = _range(tr, "speed_kmh", positive=True, scale=1 / 3.6)
    if speed[1] > 100.0:
        raise ConfigError(path, tr.name("speed_kmh"), "speeds up to 360 km/h", tr.data["speed_kmh"], has_got=True)
    interval = _range(tr, "interval_s", positive=True)

    g = top.mapping("ground")
    g.reject_unknown(("shear_wave_speed_m_s", "poisson_ratio", "density_kg_m3", "material_damping_ratio",
                      "rayleigh_amplitude", "horizontal_ratio", "layer_thickness_m", "layer_damping",
                      "track_filter", "rail_spread_m", "footprint_eccentricity", "source_half_length_m",
                      "entry_taper_m", "impulse_tail_s"))
    ld = g.mapping("layer_damping")
    ld.reject_unknown(("vertical", "horizontal"))
    half = g.number("source_half_length_m", 30.0, positive=True, maximum=200.0)
    taper = g.number("entry_taper_m", 5.0, positive=True)
    if taper >= half:
        raise ConfigError(path, g.name("entry_taper_m"), f"less than source_half_length_m ({half:g} m)", taper,
                          has_got=True)
    spread = g.number("rail_spread_m", 0.8, positive=True, maximum=5.0)

    b = top.mapping("building", {})
    b.reject_unknown(("foundation_corner_hz", "top_floor"))
    tf = b.mapping("top_floor", {"vertical": {"frequency_hz": 16.0, "damping": 0.04},
                                 "horizontal": {"frequency_hz": 11.0, "damping": 0.05}})
    tf.reject_unknown(("vertical", "horizontal"))

    gauge = line.number("gauge_m", 1.435, positive=True, maximum=3.0)
    y_min = 0.5 * SLEEPER_LENGTH_M + 0.5        # clear of the sleepers' footprint (ground.py)
    receivers, seen = [], set()
    for r in top.items("receivers"):
        r.reject_unknown(("id", "x_m", "y_m", "location", "axes"))
        rid = r.string("id")
        if not rid or "/" in rid or rid in seen:
            raise ConfigError(path, r.name("id"), "a unique id without '/'", rid, has_got=True)
        seen.add(rid)
        axes = r.strings("axes", ["z"])
        for i, a in enumerate(axes):
            if a not in AXES or axes.index(a) != i:
                raise ConfigError(path, f"{r.name('axes')}[{i}]", "one of x, y, z, each once", a, has_got=True)
        y = r.number("y_m")
        if abs(y) < y_min:
            raise ConfigError(path, r.name("y_m"), f"a distance from the track centreline of at least {y_min:g} m "
                              "(half a sleeper + 0.5 m)", y, has_got=True)
        receivers.append(Receiver(rid, r.number("x_m", 0.0), y, r.string("location", "ground", choices=LOCATIONS),
                                  tuple(axes)))
    if not receivers:
        raise ConfigError(path, "receivers", "at least one receiver")

    n = top.mapping("noise", {})
    n.reject_unknown(("microtremor", "road", "self_noise_v_rms"))
    mt = n.mapping("microtremor", {})
    mt.reject_unknown(("rms_m_s", "band_hz", "corners_hz"))
    mt_band = _range(mt, "band_hz", [1.0, 50.0], positive=True)
    mt_corners = _range(mt, "corners_hz", [1.5, 12.0], positive=True)
    if mt_band[1] >= fs / 2 or mt_corners[1] >= fs / 2:
        raise ConfigError(path, mt.name("band_hz"), f"frequencies below the Nyquist frequency {fs / 2:g} Hz")
    rd = n.mapping("road", {})
    rd.reject_unknown(("rate_per_hour", "peak_m_s", "band_hz", "duration_s", "road_y_m", "reference_distance_m"))
    road_band = _range(rd, "band_hz", [8.0, 25.0], positive=True)
    if road_band[1] >= fs / 2:
        raise ConfigError(path, rd.name("band_hz"), f"frequencies below the Nyquist frequency {fs / 2:g} Hz")

    ins = top.mapping("instrument", {})
    ins.reject_unknown(("natural_frequency_hz", "damping", "sensitivity_v_per_m_s", "adc_bits", "full_scale_v"))
    bits = ins.integer("adc_bits", 24, minimum=8)
    if bits > 32:
        raise ConfigError(path, ins.name("adc_bits"), "an integer <= 32", bits, has_got=True)

    dt = top.mapping("drop_test", {})
    dt.reject_unknown(("mass_kg", "height_m", "pulse_ms", "restitution", "hits", "interval_s", "sample_rate_hz",
                       "force_noise_n", "force_full_scale_n", "double_hits", "clipped_hits", "rail"))
    drop = {"mass_kg": dt.number("mass_kg", 50.0, positive=True),
            "height_m": dt.number("height_m", 1.0, positive=True, maximum=5.0),
            "pulse_s": dt.number("pulse_ms", 3.0, positive=True, maximum=50.0) * 1e-3,
            "restitution": dt.number("restitution", 0.4, nonnegative=True, maximum=1.0),
            "hits": dt.integer("hits", 10, minimum=1),
            "interval_s": dt.number("interval_s", 4.0, minimum=1.0),
            "sample_rate_hz": dt.number("sample_rate_hz", 2048.0, minimum=200.0, maximum=50000.0),
            "force_noise_n": dt.number("force_noise_n", 100.0, nonnegative=True),
            "force_full_scale_n": dt.number("force_full_scale_n", 200e3, positive=True),
            "double_hits": dt.integer("double_hits", 1, minimum=0),
            "clipped_hits": dt.integer("clipped_hits", 1, minimum=0),
            "rail": dt.string("rail", "near", choices=("near", "far"))}
    if drop["double_hits"] + drop["clipped_hits"] > drop["hits"]:
        raise ConfigError(path, dt.name("hits"), "at least double_hits + clipped_hits hits", drop["hits"], has_got=True)

    cfg = WorldConfig(
        path=str(path), name=top.string("name"), description=top.string("description", ""), sample_rate_hz=fs,
        start_epoch_s=top.number("start_epoch_s", 0.0, nonnegative=True), truth_log=top.boolean("truth_log", False),
        track=track, gauge_m=gauge, defect=defect,
        irregularity_class=irr, vehicles=tuple(mix), speed_m_s=speed, interval_s=interval,
        force_model=line.string("force_model", "physics", choices=FORCE_MODELS),
        first_passage_s=tr.number("first_passage_s", 10.0, nonnegative=True),
        draw_model=tr.boolean("draw_model", False),
        shear_wave_speed_m_s=g.number("shear_wave_speed_m_s", positive=True),
        poisson_ratio=g.number("poisson_ratio", 0.33, minimum=0.0, maximum=0.45),
        density_kg_m3=g.number("density_kg_m3", 1900.0, positive=True),
        material_damping_ratio=g.number("material_damping_ratio", 0.04, nonnegative=True, maximum=0.5),
        rayleigh_amplitude=g.number("rayleigh_amplitude", 0.2, positive=True),
        horizontal_ratio=g.number("horizontal_ratio", 0.65, positive=True, maximum=3.0),
        layer_thickness_m=g.number("layer_thickness_m", positive=True),
        layer_damping_vertical=ld.number("vertical", positive=True, maximum=1.0),
        layer_damping_horizontal=ld.number("horizontal", positive=True, maximum=1.0),
        track_filter=_mode(g.mapping("track_filter", {"frequency_hz": 70.0, "damping": 0.5})),
        rail_spread_m=spread, footprint_eccentricity=g.number("footprint_eccentricity", 1.0, minimum=0.0, maximum=1.0),
        source_half_length_m=half, entry_taper_m=taper,
        impulse_tail_s=g.number("impulse_tail_s", 3.0, positive=True, maximum=20.0),
        foundation_corner_hz=b.number("foundation_corner_hz", 45.0, positive=True),
        floor_vertical=_mode(tf.mapping("vertical")), floor_horizontal=_mode(tf.mapping("horizontal")),
        receivers=tuple(receivers),
        microtremor_rms_m_s=mt.number("rms_m_s", 3e-6, nonnegative=True), microtremor_band_hz=mt_band,
        microtremor_corners_hz=mt_corners,
        road_rate_per_hour=rd.number("rate_per_hour", 60.0, nonnegative=True),
        road_peak_m_s=_range(rd, "peak_m_s", [2e-5, 1.5e-4], nonnegative=True), road_band_hz=road_band,
        road_duration_s=_range(rd, "duration_s", [2.0, 6.0], positive=True),
        road_y_m=rd.number("road_y_m", 40.0), road_reference_distance_m=rd.number("reference_distance_m", 30.0,
                                                                                    positive=True),
        self_noise_v_rms=n.number("self_noise_v_rms", 2e-6, nonnegative=True),
        natural_frequency_hz=ins.number("natural_frequency_hz", 4.5, positive=True),
        damping=ins.number("damping", 0.7, positive=True, maximum=2.0),
        sensitivity_v_per_m_s=ins.number("sensitivity_v_per_m_s", 28.8, positive=True),
        adc_bits=bits, full_scale_v=ins.number("full_scale_v", 2.5, positive=True),
        drop=drop)
    if cfg.natural_frequency_hz >= fs / 2:
        raise ConfigError(path, "instrument.natural_frequency_hz", f"below the Nyquist frequency {fs / 2:g} Hz",
                          cfg.natural_frequency_hz, has_got=True)
    return cfg

