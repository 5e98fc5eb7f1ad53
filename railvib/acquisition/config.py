"""The sensors file of one data-acquisition device (config/sensors/*.yaml), validated on load.

    device: site_a_daq1
    chunk_s: 0.05              # chunk length [s]
    silence_timeout_s: 1.0     # no data for this long: an ERROR on /diagnostics (checked every 0.5 s)
    backend: {type: udp, port: 8888, sample_rate_hz: 100}
    # udp and serial also take max_samples (per datagram/line and channel; default 1 s of samples),
    # max_future_s (60), max_past_s (0: off): see backends/base.py TimeGuard
    sensors:
      - id: geo_found           # topic /railvib/sensors/geo_found
        kind: geophone          # geophone | accelerometer
        location: foundation    # DIN 4150-3 location: foundation | top_floor | floor_slab
        axes:
          - {axis: z, channel: EHZ, calibration: {input: geophone, volts_per_count: 2.4e-7}}
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass

from railvib.acquisition.calibration import KINDS, Calibration
from railvib.config import ConfigError, Fields, load_yaml
from railvib.standards.din4150_3 import Location
from railvib.topics import sensor_topic


@dataclass(frozen=True)
class AxisConfig:
    axis: str
    channel: str
    calibration: Calibration


@dataclass(frozen=True)
class SensorConfig:
    id: str
    kind: str
    location: str
    axes: tuple


@dataclass(frozen=True)
class DeviceConfig:
    path: str
    device: str
    chunk_s: float
    silence_timeout_s: float
    backend: dict
    sensors: tuple

    def channel_map(self) -> dict:
        """device channel → (sensor id, axis)."""
        return {ax.channel: (s.id, ax.axis) for s in self.sensors for ax in s.axes}


#: DIN 4150-3 measuring locations a sensor may stand at
LOCATIONS = tuple(loc.value for loc in Location)

_CAL_FIELDS = ("input", "unit", "volts_per_count", "sensitivity", "natural_frequency_hz", "damping",
               "correct_response", "corrected_corner_hz", "integration_highpass_hz", "full_scale_counts")


def _calibration(f: Fields) -> Calibration:
    f.reject_unknown(_CAL_FIELDS)
    kind = f.string("input", choices=KINDS)
    d = Calibration()
    unit_choices = {"velocity": ("m/s", "mm/s"), "acceleration": ("m/s^2", "g")}.get(kind)
    unit = f.string("unit", unit_choices[0] if unit_choices else d.unit, choices=unit_choices) if unit_choices else d.unit
    fs_counts = f.raw("full_scale_counts", None)
    return Calibration(
        input=kind, unit=unit,
        volts_per_count=f.number("volts_per_count", d.volts_per_count, positive=True),
        sensitivity=f.number("sensitivity", 10.0 if kind == "accelerometer" else d.sensitivity, positive=True),
        natural_frequency_hz=f.number("natural_frequency_hz", d.natural_frequency_hz, positive=True),
        damping=f.number("damping", d.damping, positive=True),
        correct_response=f.boolean("correct_response", d.correct_response),
        corrected_corner_hz=f.number("corrected_corner_hz", d.corrected_corner_hz, positive=True),
        integration_highpass_hz=f.number("integration_highpass_hz", d.integration_highpass_hz, positive=True),
        full_scale_counts=None if fs_counts is None else f.number("full_scale_counts", positive=True),
    )


def _check_host(path, host: str) -> None:
    """ConfigError unless ``host`` is an IPv4 address or a name that resolves to one."""
    import socket
    try:
        socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError, ValueError) as exc:
        raise ConfigError(path, "backend.host", f"an IPv4 address or a resolvable host name ({exc})", host,
                          has_got=True) from None


def _guard_fields(b: Fields) -> None:
    """The bounds of a streaming backend (see backends/base.py TimeGuard)."""
    if b.raw("max_samples", None) is not None:
        n = b.integer("max_samples", minimum=1)
        if n > 1_000_000:
            raise ConfigError(b.path, "backend.max_samples", "an integer <= 1000000", n, has_got=True)
    b.number("max_future_s", 60.0, positive=True)
    b.number("max_past_s", 0.0, nonnegative=True)


def load_device_config(path) -> DeviceConfig:
    path = pathlib.Path(path)
    top = Fields(load_yaml(path), path)
    top.reject_unknown(("device", "chunk_s", "silence_timeout_s", "backend", "sensors"))
    from railvib.acquisition.backends import registry
    backends = registry()
    b = top.mapping("backend")
    btype = b.string("type", choices=backends)
    b.reject_unknown(backends[btype].FIELDS)
    backend = dict(b.data)
    if btype == "file":
        p = pathlib.Path(b.string("path"))
        backend["path"] = str(p if p.is_absolute() else (path.parent / p).resolve())
        if not pathlib.Path(backend["path"]).is_file():
            raise ConfigError(path, "backend.path", "an existing CSV, WAV or NPZ file", b.data["path"], has_got=True)
        b.string("pace", "realtime", choices=("realtime", "fast"))
        b.boolean("loop", False)
        b.number("epoch_s", 0.0)
    elif btype == "udp":
        port = b.integer("port", minimum=1)
        if port > 65535:
            raise ConfigError(path, "backend.port", "a UDP port 1..65535", port, has_got=True)
        b.number("sample_rate_hz", 100.0, positive=True, maximum=1e6)
        _check_host(path, b.string("host", "0.0.0.0"))
        _guard_fields(b)
    elif btype == "serial":
        from railvib.acquisition.backends.serial_line import _BAUD
        dev = b.string("port")
        if not pathlib.Path(dev).exists():
            raise ConfigError(path, "backend.port", "an existing serial device (is it plugged in?)", dev, has_got=True)
        baud = b.integer("baud", 921600, minimum=1)
        if baud not in _BAUD:
            raise ConfigError(path, "backend.baud", "one of " + ", ".join(map(str, sorted(_BAUD))), baud, has_got=True)
        _guard_fields(b)
    elif btype == "sim":
        from railvib.acquisition.backends.sim_world import world_channels
        from railvib.world import resolve_world_path
        if not resolve_world_path(b.string("world"), path.parent).is_file():
            raise ConfigError(path, "backend.world", "an existing world file (config/worlds/*.yaml)",
                              b.data["world"], has_got=True)
        world_file, world_chans = world_channels(b.data["world"], path.parent)
        backend["world"] = str(world_file)
        b.integer("seed", 1, minimum=0)
        b.string("pace", "realtime", choices=("realtime", "fast"))
        b.number("block_s", 0.05, positive=True, maximum=10.0)
        if b.raw("epoch_s", None) is not None:
            b.number("epoch_s", nonnegative=True)
        if b.raw("duration_s", None) is not None:
            b.number("duration_s", positive=True)
        if b.raw("truth_path", None) is not None:
            tp = pathlib.Path(b.string("truth_path"))
            backend["truth_path"] = str(tp if tp.is_absolute() else (path.parent / tp).resolve())
    sensors = []
    seen_channels, seen_ids = {}, set()
    for s in top.items("sensors"):
        s.reject_unknown(("id", "kind", "location", "axes"))
        sid = s.string("id")
        try:
            sensor_topic(sid)
        except ValueError as exc:
            raise ConfigError(path, s.name("id"), str(exc).split(": ", 1)[1], sid, has_got=True) from None
        if sid in seen_ids:
            raise ConfigError(path, s.name("id"), "a sensor id used once", sid, has_got=True)
        seen_ids.add(sid)
        axes = []
        for a in s.items("axes"):
            a.reject_unknown(("axis", "channel", "calibration"))
            ch = a.string("channel")
            if ch in seen_channels:
                raise ConfigError(path, a.name("channel"), f"a channel used once (also {seen_channels[ch]})", ch,
                                  has_got=True)
            seen_channels[ch] = a.name("channel")
            axes.append(AxisConfig(a.string("axis"), ch, _calibration(a.mapping("calibration"))))
        if not axes:
            raise ConfigError(path, s.name("axes"), "at least one axis")
        location = s.raw("location", "foundation")
        if location not in LOCATIONS:
            raise ConfigError(path, s.name("location"), "a DIN 4150-3 location: one of " + ", ".join(LOCATIONS),
                              location, has_got=True)
        sensors.append(SensorConfig(sid, s.string("kind", choices=("geophone", "accelerometer")), location,
                                    tuple(axes)))
    if not sensors:
        raise ConfigError(path, "sensors", "at least one sensor")
    if btype == "sim":
        for ch, where in seen_channels.items():
            if ch not in world_chans:
                raise ConfigError(path, where, f"a channel of the world {world_file.name}: one of "
                                  + ", ".join(world_chans), ch, has_got=True)
    return DeviceConfig(str(path), top.string("device"), top.number("chunk_s", 0.05, positive=True, maximum=10.0),
                        top.number("silence_timeout_s", 1.0, positive=True), backend, tuple(sensors))


def make_backend(cfg: DeviceConfig):
    from railvib.acquisition.backends import registry
    kw = {k: v for k, v in cfg.backend.items() if k != "type"}
    cls = registry()[cfg.backend["type"]]
    if cfg.backend["type"] in ("udp", "sim"):
        kw["channels"] = list(cfg.channel_map())
    return cls(**kw)
