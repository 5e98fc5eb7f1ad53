"""The sensors file of one data-acquisition device (config/sensors/*.yaml), validated on load.

    device: site_a_daq1
    chunk_s: 0.05              # chunk length [s]
    silence_timeout_s: 1.0     # no data for this long: an ERROR on /diagnostics (checked every 0.5 s)
    backend: {type: udp, port: 8888, sample_rate_hz: 100}
    # udp and serial also take max_samples (per datagram/line and channel; default 1 s of samples),
    # max_future_s (60), max_past_s (0: off): see backends/base.py TimeGuard
    # seedlink: host, port, response_file (StationXML), channels NET.STA.LOC.CHA (backends/seedlink.py);
    # audio: device, sample_rate_hz, output_rate_hz, volts_full_scale, channels ch0.. (backends/audio.py);
    # file: CSV, WAV, NPZ, miniSEED or SAC (channels of the last two: their SEED ids)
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
    vertical_axis: str | None = None   # the vertical axis ("" = none: every axis horizontal)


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


def _response_fields(path, b: Fields, backend: dict) -> None:
    """``response_file`` (StationXML, resolved against the sensors file) and ``response_frequency_hz``."""
    if b.raw("response_file", None) is not None:
        rp = pathlib.Path(b.string("response_file"))
        backend["response_file"] = str(rp if rp.is_absolute() else (path.parent / rp).resolve())
        if not pathlib.Path(backend["response_file"]).is_file():
            raise ConfigError(path, "backend.response_file", "an existing StationXML file", b.data["response_file"],
                              has_got=True)
    if b.raw("response_frequency_hz", None) is not None:
        if b.raw("response_file", None) is None:
            raise ConfigError(path, "backend.response_frequency_hz", "only with a response_file",
                              b.data["response_frequency_hz"], has_got=True)
        b.number("response_frequency_hz", positive=True)


def _vertical_axis(path, s: Fields, location: str, axes: list):
    """``vertical_axis``: an axis of the sensor, or ``none`` (every axis horizontal); default z if it
    has one. DIN 4150-3 needs it on the top floor and on floor slabs (which axes are judged)."""
    v = s.raw("vertical_axis", None)
    if v is None:
        if "z" in axes or location == "foundation":
            return None
        raise ConfigError(path, s.name("vertical_axis"), f"the vertical axis ({', '.join(axes)} or none) of a "
                          f"{location} sensor without a z axis (DIN 4150-3 judges axes by orientation there)")
    if v == "none":
        return ""
    if v not in axes:
        raise ConfigError(path, s.name("vertical_axis"), f"one of this sensor's axes ({', '.join(axes)}) or none",
                          v, has_got=True)
    return v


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
            raise ConfigError(path, "backend.path", "an existing CSV, WAV, NPZ, miniSEED or SAC file", b.data["path"],
                              has_got=True)
        b.string("pace", "realtime", choices=("realtime", "fast"))
        b.boolean("loop", False)
        b.number("epoch_s", 0.0)
        from railvib.io.tabular import SEISMIC_SUFFIXES
        seismic = pathlib.Path(backend["path"]).suffix.lower() in SEISMIC_SUFFIXES
        if seismic and b.raw("epoch_s", None) is not None:
            raise ConfigError(path, "backend.epoch_s", "no epoch_s for a miniSEED or SAC file (it carries its own "
                              "time)", b.data["epoch_s"], has_got=True)
        if not seismic and b.raw("response_file", None) is not None:
            raise ConfigError(path, "backend.response_file", "a StationXML response only for a miniSEED or SAC file",
                              b.data["response_file"], has_got=True)
        _response_fields(path, b, backend)
    elif btype == "seedlink":
        _check_host(path, b.string("host", "127.0.0.1"))
        port = b.integer("port", 18000, minimum=1)
        if port > 65535:
            raise ConfigError(path, "backend.port", "a TCP port 1..65535", port, has_got=True)
        b.number("network_timeout_s", 10.0, positive=True, maximum=3600.0)
        b.number("max_backoff_s", 30.0, positive=True, maximum=3600.0)
        b.integer("max_queue_records", 10000, minimum=1)
        _response_fields(path, b, backend)
        _guard_fields(b)
    elif btype == "audio":
        from railvib.acquisition.backends.audio import MAX_RATE_HZ, decimation_factor, default_output_rate
        dev = b.raw("device", None)
        if dev is not None and (isinstance(dev, bool) or not isinstance(dev, (int, str)) or
                                (isinstance(dev, int) and dev < 0)):
            raise ConfigError(path, "backend.device", "a device index >= 0 or a part of its name", dev, has_got=True)
        fs = b.number("sample_rate_hz", 48000.0, positive=True)
        if fs > MAX_RATE_HZ:
            raise ConfigError(path, "backend.sample_rate_hz", f"a device rate of at most {MAX_RATE_HZ:g} Hz", fs,
                              has_got=True)
        fo = b.number("output_rate_hz", default_output_rate(fs), positive=True)
        if fo > fs:
            raise ConfigError(path, "backend.output_rate_hz", f"the chain's rate, at most the device rate "
                              f"sample_rate_hz {fs:g} Hz", fo, has_got=True)
        if decimation_factor(fs, fo) is None:
            k = max(1, int(fs // fo))
            raise ConfigError(path, "backend.output_rate_hz", f"sample_rate_hz {fs:g} divided by an integer "
                              f"(e.g. {fs / k:g} or {fs / (k + 1):g})", fo, has_got=True)
        b.number("volts_full_scale", 1.0, positive=True)
        b.number("block_s", 0.02, positive=True, maximum=1.0)
        b.number("max_queue_s", 10.0, positive=True, maximum=600.0)
        b.number("max_backoff_s", 30.0, positive=True, maximum=3600.0)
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
        s.reject_unknown(("id", "kind", "location", "axes", "vertical_axis"))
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
                                    tuple(axes), _vertical_axis(path, s, location, [a.axis for a in axes])))
    if not sensors:
        raise ConfigError(path, "sensors", "at least one sensor")
    if btype == "seedlink":
        from railvib.acquisition.backends.seedlink import split_seed_id
        for ch, where in seen_channels.items():
            try:
                split_seed_id(ch)
            except ValueError as exc:
                raise ConfigError(path, where, str(exc).rsplit(", got", 1)[0], ch, has_got=True) from None
    if btype == "audio":
        from railvib.acquisition.backends.audio import CHANNEL_RE
        for ch, where in seen_channels.items():
            if not CHANNEL_RE.match(ch):
                raise ConfigError(path, where, "an audio input ch0, ch1, ... (the interface's inputs)", ch,
                                  has_got=True)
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
    if cfg.backend["type"] in ("udp", "sim", "seedlink", "audio"):
        kw["channels"] = list(cfg.channel_map())
    if cfg.backend.get("response_file"):
        kw["calibrations"] = {a.channel: a.calibration for s in cfg.sensors for a in s.axes}
        kw["calibration_fields"] = {a.channel: f"sensors[{i}].axes[{j}].calibration"
                                    for i, s in enumerate(cfg.sensors) for j, a in enumerate(s.axes)}
    return cls(**kw)
