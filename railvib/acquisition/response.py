"""Counts → SI of a seismic channel from its StationXML response (ObsPy ``read_inventory``).

The factor is the channel's **overall sensitivity** (InstrumentSensitivity: counts per input
unit at one frequency): as stated in the file at its own frequency, or, with ``frequency_hz``,
recalculated by ObsPy from the response stages at that frequency. It is flat-band scaling only
(like the sensors file's ``volts_per_count`` / ``sensitivity``); the shape of the response
(a geophone's corner) is not removed. Input units M/S give velocity, M/S**2 acceleration.
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass

from railvib.acquisition.backends.base import DeviceError

#: StationXML input units → the calibration input they need in the sensors file
UNITS = {"M/S": "velocity", "M/S**2": "acceleration", "M/S2": "acceleration"}


@dataclass(frozen=True)
class ChannelResponse:
    seed_id: str
    counts_per_unit: float   # overall sensitivity [counts per m/s or per m/s²]
    frequency_hz: float      # where it holds [Hz]
    input: str               # velocity | acceleration

    def note(self) -> str:
        unit = "m/s" if self.input == "velocity" else "m/s^2"
        return f"{self.seed_id}: {self.counts_per_unit:.6g} counts per {unit} at {self.frequency_hz:g} Hz"


def load_inventory(path, field: str = "backend.response_file"):
    """The ObsPy Inventory of a StationXML file; DeviceError naming ``field``."""
    p = pathlib.Path(path)
    if not p.is_file():
        raise DeviceError(field, f"no such StationXML file: {p}")
    try:
        from obspy import read_inventory
        return read_inventory(str(p))
    except Exception as exc:  # lxml, ObsPy: a damaged or foreign file
        raise DeviceError(field, f"{p}: not a readable StationXML file ({type(exc).__name__}: "
                          f"{str(exc)[:120]})") from None


def channel_response(inventory, seed_id: str, when_s: float | None = None, frequency_hz: float | None = None,
                     field: str = "backend.response_file", source: str = "") -> ChannelResponse:
    """The overall sensitivity of ``seed_id`` (NET.STA.LOC.CHA) at epoch time ``when_s`` (None: any
    epoch of the channel); DeviceError naming ``field`` when the file does not have the channel."""
    from obspy import UTCDateTime
    try:
        net, sta, loc, cha = seed_id.split(".")
    except ValueError:
        raise DeviceError(field, f"channel {seed_id!r} is not a SEED id NET.STA.LOC.CHA") from None
    kw = {"network": net, "station": sta, "location": loc, "channel": cha}
    if when_s is not None:
        kw["time"] = UTCDateTime(when_s)
    sel = inventory.select(**kw)
    chans = [c for n in sel for s in n for c in s if c.response is not None]
    if not chans:
        have = sorted(f"{n.code}.{s.code}.{c.location_code}.{c.code}" for n in inventory for s in n for c in s)
        when = f" at {UTCDateTime(when_s)}" if when_s is not None else ""
        raise DeviceError(field, f"{source or 'the StationXML file'} has no response for channel {seed_id}{when}; "
                          f"it has: {', '.join(have[:12]) or 'no channels'}{' ...' if len(have) > 12 else ''}")
    resp = chans[0].response
    if frequency_hz is not None:
        try:
            resp.recalculate_overall_sensitivity(frequency_hz)
        except Exception as exc:
            raise DeviceError(field, f"{seed_id}: cannot recalculate the sensitivity at {frequency_hz:g} Hz "
                              f"({type(exc).__name__}: {str(exc)[:100]})") from None
    sens = resp.instrument_sensitivity
    unit = (sens.input_units or "").upper() if sens is not None else ""
    if sens is None or not sens.value or unit not in UNITS:
        raise DeviceError(field, f"{seed_id}: the response has no overall sensitivity in M/S or M/S**2 "
                          f"(input units {unit or 'none'})")
    return ChannelResponse(seed_id, abs(float(sens.value)), float(sens.frequency), UNITS[unit])


def check_calibrations(responses: dict, calibrations: dict, field_of: dict) -> None:
    """Each channel scaled by its response must be calibrated in the sensors file as plain SI
    (``input: velocity, unit: m/s`` or ``input: acceleration, unit: m/s^2``); DeviceError otherwise."""
    for ch, r in responses.items():
        cal = calibrations.get(ch)
        if cal is None:
            continue
        want = ("velocity", "m/s") if r.input == "velocity" else ("acceleration", "m/s^2")
        if (cal.input, cal.unit) != want:
            raise DeviceError(field_of.get(ch, "calibration"), f"{ch} is scaled by its StationXML response to "
                              f"{want[1]}: expected calibration {{input: {want[0]}, unit: {want[1]}}}, got "
                              f"{{input: {cal.input}, unit: {cal.unit}}}")
