"""DIN 4150-3 / DIN 4150-2 / FTA metrics of a recorded velocity file, a bag or a sensors file: the core
of ``railvib analyze`` (its parsing and printing: railvib/cli/analyze.py)."""
from __future__ import annotations

import math
import sys

import numpy as np

from railvib.evaluation import EvaluationSettings, evaluate, settings_dict, worst
from railvib.io.tabular import RecordError, read_record
from railvib.signal.meter import analyze_record
from railvib.standards import din45669_1


#: a PPV above this [m/s] is no ground or building vibration from traffic (DIN 4150-3's guideline
#: values are 3–50 mm/s; blasting rarely passes 0.1 m/s): the input is not a velocity in m/s
MAX_PLAUSIBLE_PPV_M_S = 1.0


def _short(x: float) -> str:
    """1.4e8, 2.5e3, 1.23e-5: a number for a one-line message."""
    return f"{x:.3g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def verdict_differences(channels: dict, periods: list, settings) -> list[str]:
    """Why a channel's DIN 4150-2 verdict in the table differs from its period line's (the same
    period): the table takes the record for the whole reference period (KB_FTr over T_r with the
    record's cycles repeated, unless trains_per_hour says how many), the period line judges the
    cycles of the sample clock's period so far over the same T_r. One sentence per difference."""
    out = []
    for pv in periods:
        if pv.get("period") != settings.period:
            continue
        for axis, x in pv.get("axes", {}).items():
            name = f"{pv['sensor_id']}/{axis}"
            c = channels.get(name)
            if c is None or c["din4150_2"].get("verdict") in (None, "not evaluated") or x.get("verdict") is None:
                continue
            if c["din4150_2"]["verdict"] == x["verdict"]:
                continue
            basis = ("the record's cycles repeated over the whole reference period" if settings.trains_per_hour is None
                     else f"{settings.trains_per_hour:g} trains per hour")
            out.append(f"{name}: DIN 4150-2 {c['din4150_2']['verdict']!r} in the table, {x['verdict']!r} in the "
                       f"{pv['period']} line of {pv['date']}: the table judges KB_FTr "
                       f"{c['din4150_2']['kb_ftr']:.3f} from {basis} (give --trains-per-hour for the line's traffic), "
                       f"the line KB_FTr {x['kb_ftr']:.3f} from the period's cycles so far "
                       f"(coverage {pv['coverage']:.0%}{', not ended' if not pv.get('complete') else ''})")
    return out


def plausibility_warnings(channels: dict, source: str, hint: str = "",
                          question: str = "is the file a velocity in m/s?") -> list[str]:
    """Warnings for physically absurd values in a report's channels (name → the dict of
    railvib.evaluation.evaluate): a PPV above MAX_PLAUSIBLE_PPV_M_S. One warning for all channels,
    naming the largest, asking ``question``; ``hint`` is appended (e.g. the option that sets the unit)."""
    limit_mm_s = MAX_PLAUSIBLE_PPV_M_S * 1e3
    bad = {n: c["ppv_mm_s"] for n, c in channels.items()
           if c.get("ppv_mm_s") is not None and math.isfinite(c["ppv_mm_s"]) and c["ppv_mm_s"] > limit_mm_s}
    if not bad:
        return []
    name = max(bad, key=bad.get)
    more = f", and {len(bad) - 1} more channel{'s' if len(bad) > 2 else ''}" if len(bad) > 1 else ""
    return [f"{source}: channel {name!r}{more}: implausible: PPV {_short(bad[name])} mm/s > {limit_mm_s:g} mm/s — "
            f"{question}{' ' + hint if hint else ''}"]


#: RMS of the quietest second below which a site record is implausibly quiet [m/s]: a geophone or
#: accelerometer and its digitiser on a site stay above ~0.1 µm/s (a file in m/s read with --unit mm/s
#: lands 1000× below its true level, where nothing else shows it: the PPV still looks like a vibration)
MIN_PLAUSIBLE_FLOOR_M_S = 3e-8


#: sample values beyond this [m/s] are refused: no velocity, and their squares overflow float64
MAX_COMPUTABLE_M_S = 1e100


def dead_channel_warnings(v_m_s, names, source: str) -> list[str]:
    """A warning for each channel whose every sample is the same value (a dead channel, a sensor not
    connected): its PPV, KB and verdicts say nothing about the site."""
    out = []
    for name, v in zip(names, v_m_s):
        if v.size and np.all(v == v[0]):
            out.append(f"{source}: channel {name!r} is constant ({_short(float(v[0]))} m/s) over the whole record: a "
                       "dead channel or a sensor not connected? Its PPV, KB and verdicts say nothing about the site")
    return out


def quiet_floor_warnings(v_m_s, fs_hz: float, names, source: str, hint: str) -> list[str]:
    """A warning when a channel's quietest complete second (mean removed) has an RMS below
    :data:`MIN_PLAUSIBLE_FLOOR_M_S` (an all-zero second, a synthetic record, is not judged)."""
    n = int(fs_hz)
    if n < 1 or v_m_s.shape[1] < n:
        return []
    k = v_m_s.shape[1] // n
    w = v_m_s[:, :k * n].reshape(len(names), k, n)
    with np.errstate(over="ignore", invalid="ignore"):
        rms = np.sqrt(np.mean((w - w.mean(axis=2, keepdims=True)) ** 2, axis=2))
    rms = np.where(rms > 0, rms, np.inf).min(axis=1)
    low = {nm: r for nm, r in zip(names, rms) if r < MIN_PLAUSIBLE_FLOOR_M_S}
    if not low:
        return []
    name = min(low, key=low.get)
    return [f"{source}: channel {name!r}: its quietest second has an RMS of {low[name] * 1e6:.3g} µm/s, below what a "
            f"sensor and digitiser on a site ever show (~0.1 µm/s): is the level right? {hint}".rstrip()]


def force_columns(names) -> list[str]:
    """The columns of a record whose header says force [N] (railvib.prediction.predict.is_force_column)
    or that belong to railvib simulate's forces CSV (contacts_per_row)."""
    from railvib.prediction.predict import CONTACTS_COLUMN, is_force_column
    return [n for n in names if is_force_column(n) or n.strip().lower() == CONTACTS_COLUMN]


def triaxial_groups(names) -> list[tuple]:
    """Columns that form a triaxial sensor: a common prefix and the suffixes x, y, z (``geo_x``, ``geo_y``,
    ``geo_z`` or ``geo.x`` ...); for the peak vector sum."""
    import re
    by_prefix = {}
    for n in names:
        m = re.match(r"^(.*?)[_.\-/]?([xyzXYZ])$", n)
        if m:
            by_prefix.setdefault(m.group(1), {})[m.group(2).lower()] = n
    return [tuple(d[a] for a in "xyz") for d in by_prefix.values() if set(d) == {"x", "y", "z"}]


def comparator_settings(settings: EvaluationSettings, campaign: str = "railvib", vehicles=None,
                        nominal_speed_kmh=None, time_zone: str = "UTC", working_range: str = "railway",
                        indicative_kb: bool = False):
    """ComparatorSettings of an offline analysis: ``vehicles`` a list of ids (None: all; []: no speed
    estimate), ``nominal_speed_kmh`` the fallback speed [km/h] (None: none)."""
    import math
    from railvib.monitoring.axle_speed import SpeedSettings
    from railvib.monitoring.comparator import ComparatorSettings
    if nominal_speed_kmh is not None and not (math.isfinite(nominal_speed_kmh) and nominal_speed_kmh > 0):
        raise ValueError(f"--nominal-speed-kmh {nominal_speed_kmh:g}: expected a speed > 0")
    nominal = nominal_speed_kmh / 3.6 if nominal_speed_kmh else math.nan
    try:
        return ComparatorSettings(evaluation=settings, campaign=campaign,
                                  vehicles=None if vehicles is None else tuple(vehicles),
                                  speed=SpeedSettings(nominal_speed_m_s=nominal), time_zone=time_zone,
                                  working_range=working_range, indicative_kb=indicative_kb)
    except ValueError as exc:
        raise ValueError(f"--time-zone: {exc}" if "time zone" in str(exc) else str(exc)) from None


def parse_vehicles(text):
    """``--vehicles``: None → all, "none" → [], "a,b" → ["a", "b"]."""
    if text is None:
        return None
    if text.strip().lower() == "none":
        return []
    ids = [v.strip() for v in text.split(",") if v.strip()]
    if not ids:
        raise ValueError(f"--vehicles {text!r}: expected comma-separated vehicle ids or 'none'")
    return ids


def analyze_chunks(chunks, settings: EvaluationSettings, source: str, problems=(), campaign: str = "railvib",
                   comp_settings=None) -> dict:
    """The live comparator's core over sensor chunks (ChunkIn, or ChunkColumns of many, in arrival
    order), without DDS."""
    from dataclasses import asdict, replace
    from railvib.monitoring.comparator import ChunkColumns, Comparator, ComparatorSettings
    cs = replace(comp_settings, evaluation=settings, campaign=campaign) if comp_settings is not None else \
        ComparatorSettings(evaluation=settings, campaign=campaign)
    comp = Comparator(cs, emit_metrics=False)
    alarms, passages = [], []
    batch = []

    def flush(chunks_):
        a, _m, p = comp.process_many(chunks_)  # the same as chunk by chunk; batches bound the memory
        alarms.extend(a)
        passages.extend(p)
    for c in chunks:
        if isinstance(c, ChunkColumns):   # a batch of a bag, in order after the chunks before it
            flush(batch)
            batch = []
            flush(c)
            continue
        batch.append(c)
        if len(batch) >= 4000:
            flush(batch)
            batch = []
    flush(batch)
    if not comp.sensors:
        raise RecordError(f"{source}: no sensor chunks to analyze")
    channels, pvs, fs, dur = {}, {}, None, 0.0
    for sid, ss in comp.sensors.items():
        res = ss.meter.results()
        fs = ss.fs_hz
        for v in ss.meter.pvs_m_s.values():
            pvs[sid] = v * 1e3
        for axis in ss.axes:
            ch = channels[f"{sid}/{axis}"] = evaluate(res[axis], ss.evaluation)
            if ss.judge3[axis]:    # DIN 4150-3 does not judge this axis at the sensor's location
                ch["din4150_3"].update(limit_mm_s=None, utilisation=None, verdict="not judged",
                                       notes=[ss.judge3[axis]])
            dur = max(dur, res[axis].duration_s)
    judged = {k: v for k, v in channels.items() if v["din4150_3"]["utilisation"] is not None}
    periods = [po.as_dict() for po in comp.take_periods()] + [po.as_dict() for po in comp.running_periods()]
    alarms.sort(key=lambda a: a.t_s)
    # episodes numbered from 1 in the order they open on the sample clock (the offline comparator
    # opens them sensor by sensor within a batch; this numbering does not depend on the batches)
    ids: dict = {}
    for a in alarms:
        a.episode_id = ids.setdefault(a.episode_id, len(ids) + 1)
    return {"input": source, "sample_rate_hz": fs, "duration_s": dur,
            "settings": settings_dict(settings), "channels": channels,
            "worst": worst(judged) if judged else {}, "periods": periods,
            "din4150_2_verdict_notes": verdict_differences(channels, periods, settings),
            "peak_vector_sum_mm_s": pvs, "alarms": [asdict(a) for a in alarms],
            "passages": [p.speed_dict() for p in passages],
            "din45672_2_classes": passage_class_averages([p.speed_dict() for p in passages]),
            "sensor_stats": {k: asdict(v) for k, v in comp.stats.items()},
            "warnings": [n for st in comp.stats.values() for n in st.notes] + list(problems)
            + plausibility_warnings(channels, source, "(the sensor's calibration)")}


def passage_class_averages(passages) -> dict:
    """DIN 45672-2 energy averages over the passages of each vehicle class ("unidentified" when no
    vehicle matched), per channel: the count, v_E and the interval r.m.s. over T1 and T2 [m/s]
    averaged energetically (sqrt of the mean square), and L_vE of the averaged v_E [dB re 5e-8 m/s]."""
    from railvib.standards import din45672_2 as d
    by: dict = {}
    for p in passages:
        for ch, r in (p.get("din45672_2") or {}).items():
            if r.get("evaluated"):
                by.setdefault(p.get("vehicle") or "unidentified", {}).setdefault(ch, []).append(r)
    out = {}
    for cls, chans in by.items():
        out[cls] = {}
        for ch, rs in chans.items():
            v_e = d.energy_average([r["v_e_m_s"] for r in rs])
            out[cls][ch] = {"passages": len(rs), "v_e_m_s": v_e, "l_ve_db": float(d.level_db(v_e)),
                            "rms_t1_m_s": d.energy_average([r["rms_t1_m_s"] for r in rs]),
                            "rms_t2_m_s": d.energy_average([r["rms_t2_m_s"] for r in rs]),
                            "reference": d.V0_NAME}
    return out


def parse_locations(text: str, channels) -> dict:
    """``--locations``: "KEY=LOCATION,..." → {channel: DIN 4150-3 location} for the channels a KEY
    names: the channel itself, or the sensor of ``geo_z``/``geo/z``/``geo.z`` (KEY ``geo``)."""
    import re
    from railvib.standards.din4150_3 import Location
    names = [loc.value for loc in Location]
    out = {}
    for item in (x.strip() for x in text.split(",")):
        key, sep, loc = (x.strip() for x in item.partition("="))
        if not sep or not key:
            raise ValueError(f"--locations {item!r}: expected CHANNEL=LOCATION (or SENSOR=LOCATION)")
        if loc not in names:
            raise ValueError(f"--locations {key}={loc}: expected a DIN 4150-3 location, one of {', '.join(names)}")
        hit = [c for c in channels if c == key or re.fullmatch(re.escape(key) + r"[_.\-/][xyzXYZ]", c)]
        if not hit:
            raise ValueError(f"--locations {key}: no channel or sensor of that name; the channels are "
                             f"{', '.join(channels)}")
        out.update({c: loc for c in hit})
    return out


def _not_judged_axes(channels: dict, where: dict) -> None:
    """Channels given a location by --locations whose axis DIN 4150-3 does not judge there (the
    vertical axis at the top floor, the horizontal ones on a floor slab), marked as the live
    comparator marks them (railvib.monitoring.comparator.din4150_3_axes; z vertical)."""
    import re
    from railvib.monitoring.comparator import din4150_3_axes
    for name, loc in where.items():
        m = re.fullmatch(r"(.+?)[_.\-/]([xyzXYZ])", name)
        if m is None:
            continue
        axes = sorted({k[-1].lower() for k in channels if re.fullmatch(re.escape(m.group(1)) + r"[_.\-/][xyzXYZ]", k)})
        note = din4150_3_axes(loc, axes).get(m.group(2).lower(), "")
        if note:
            channels[name]["din4150_3"].update(limit_mm_s=None, utilisation=None, verdict="not judged", notes=[note])


def record_passages(record, comp_settings, chunk_s: float = 0.05, locations=None) -> list[dict]:
    """Passages of a CSV/WAV record through the comparator's core (as if each column group were a
    sensor streaming ``chunk_s`` chunks): times, peaks, speed and vehicle (``analyze --json``);
    ``locations``: {channel: DIN 4150-3 location} (parse_locations; others: the settings')."""
    import re
    import numpy as np
    from railvib.monitoring.comparator import ChunkIn, Comparator
    groups: dict[str, list] = {}
    for i, name in enumerate(record.channels):
        m = re.match(r"^(.+?)[_.\-/]([xyzXYZ])$", name)   # geo_z, geo.z, geo-z, geo/z (railvib's own)
        sid, axis = (m.group(1), m.group(2).lower()) if m else (name, "z")
        if axis in [a for a, _ in groups.get(sid, [])]:
            sid, axis = name, "z"
        groups.setdefault(sid, []).append((axis, i))
    where = {sid: (locations or {}).get(record.channels[cols[0][1]], "") for sid, cols in groups.items()}
    comp = Comparator(comp_settings, emit_metrics=False)
    n = max(int(round(chunk_s * record.fs_hz)), 1)
    v = np.asarray(record.v_m_s, dtype=float)
    chunks = []
    for k, i0 in enumerate(range(0, v.shape[1], n)):
        t0 = record.t0_s + i0 / record.fs_hz
        for sid, cols in groups.items():
            chunks.append(ChunkIn(sid, t0, record.fs_hz, [a for a, _ in cols], v[[i for _, i in cols], i0:i0 + n], k,
                                  location=where.get(sid, "")))
    out = []
    for b in range(0, len(chunks), 4000):
        out += comp.process_many(chunks[b:b + 4000])[2]
    return [p.speed_dict() for p in out]


#: a bag of at least this many sensor chunks [-] shows its progress (analyze_bag's ``progress``)
PROGRESS_MIN_CHUNKS = 2000


def analyze_bag(path, settings: EvaluationSettings, comp_settings=None, site=None, progress=None,
                progress_min_chunks: int = PROGRESS_MIN_CHUNKS) -> dict:
    """The live comparator's core run over a bag's sensor chunks, without DDS.

    Chunks are fed in the bag's order (the order the recorder received them), so the alarms,
    passages and metrics are those a live comparator with the same settings produced. A bag of
    ``progress_min_chunks`` chunks or more shows a bar (a line per tenth) on ``progress`` (None: quiet).
    """
    from railvib.io.bags import (Decoder, _completeness, feed_continuity, iter_sensor_batches, open_bag,
                                 sensor_topic_names)
    from railvib.monitoring.comparator import ChunkColumns
    from railvib.monitoring.continuity import StreamContinuity
    from railvib.progress import Progress
    from railvib.topics import SENSOR_PREFIX
    info, files, records = open_bag(path)
    sensor_topics = sensor_topic_names(info)
    if not sensor_topics:
        raise RecordError(f"{path}: no sensor topics ({SENSOR_PREFIX}<id>) in the bag; it has {sorted(info.topics)}")
    dec = Decoder(info)
    total = sum(info.topics[t].count for t in sensor_topics)
    bar = Progress(total, progress if total >= progress_min_chunks else None, "analyze", "chunks")
    mcap = info.storage == "mcap"
    cont = {n: StreamContinuity() for n in sensor_topics}
    undecodable = []

    def chunks():
        """Every chunk decoded once: for the comparator and for the bag's completeness (bag info's),
        which is complete when the last chunk has gone (its problems then join info.problems)."""
        k = 0
        for batch in iter_sensor_batches(path, info, files, sensor_topics, dec, undecodable, report_damaged=True):
            if mcap:
                feed_continuity(cont, batch)
            k += len(batch)
            bar.advance(k)      # once a batch (an MCAP chunk), with the lines every count would give
            yield ChunkColumns(sensor_id=batch.sensor_id, t0_s=batch.column("stamp_s"), fs_hz=batch.column("sample_rate"),
                               axes=batch.axes, samples=batch.samples(), sequence=batch.column("sequence"),
                               flags=batch.column("flags"), gap_samples=batch.column("gap_samples"),
                               location=batch.frame_id, run_id=batch.column("run_id"))
        if mcap:
            info.completeness = _completeness(files, info, records, cont, undecodable)
        elif undecodable:
            info.problems.append(f"{undecodable[0]} (and {len(undecodable) - 1} more)" if len(undecodable) > 1
                                 else undecodable[0])
    # the campaign names the passages, as the live comparator of that campaign did
    report = analyze_chunks(chunks(), settings, str(path), info.problems, info.custom_data.get("campaign", "railvib"),
                            comp_settings)
    if site is not None:
        report["comparison"] = bag_comparison(path, info, dec, report["passages"], site)
    return report


def bag_comparison(path, info, dec, passages, site) -> dict:
    """Measured vs predicted for the passages of a bag from its recorded /railvib/forces, through
    the site's mobilities: the comparator node's computation (railvib.monitoring.passage_compare)."""
    from railvib.monitoring.passage_compare import (ErrorStats, compare, force_record_of_msg, measured_of_passage,
                                                    predicted_of_forces)
    from railvib.topics import FORCES
    by_id = {p["passage_id"]: p for p in passages}
    stats, out, unknown = ErrorStats(), [], 0
    if FORCES not in info.topics:
        return {"passages": [], "error_stats": {}, "note": f"{path}: no {FORCES} in the bag"}
    names = [r.name for r in site.receivers]
    for _topic, type_name, _t, data in iter_forces(path, info):
        m = dec.decode(type_name, data)
        p = by_id.get(m.passage_id)
        if p is None or any(o["passage_id"] == m.passage_id for o in out):
            unknown += p is None
            continue
        comps = compare(measured_of_passage(p), predicted_of_forces(force_record_of_msg(m), site.prediction_mobility, names))
        stats.add(comps)
        out.append({"passage_id": m.passage_id, "vehicle": m.vehicle, "speed_kmh": m.speed * 3.6,
                    "receivers": [c.as_dict() for c in comps]})
    return {"site": site.name, "passages": out, "error_stats": stats.as_dict(), "forces_of_unknown_passages": unknown}


def iter_forces(path, info):
    from railvib.io.bags import iter_raw
    from railvib.topics import FORCES
    return iter_raw(path, [FORCES], info)


def analyze_device_file(path, settings: EvaluationSettings, comp_settings=None) -> dict:
    """A sensors file with a ``file`` backend (config/sensors/*.yaml): its recording is read and
    calibrated exactly as the sensor_driver would (e.g. a smartphone's acceleration integrated to
    velocity), then analyzed like a bag."""
    from railvib.acquisition.config import load_device_config
    from railvib.acquisition.driver import Acquisition
    from railvib.monitoring.comparator import ChunkIn
    cfg = load_device_config(path)
    if cfg.backend["type"] != "file":
        raise RecordError(f"{path}: backend {cfg.backend['type']!r}; only a 'file' backend can be analyzed offline")
    from dataclasses import replace
    from railvib.monitoring.comparator import ComparatorSettings, SensorOptions
    opts = {s.id: SensorOptions(s.location, s.vertical_axis) for s in cfg.sensors}
    comp_settings = replace(comp_settings or ComparatorSettings(evaluation=settings), sensor_options=opts)
    acq = Acquisition(cfg)
    acq.backend.pace = "fast"
    acq.start()
    out = []
    while not acq.backend.finished:
        for c in acq.step(0.0):
            s = acq.sensors[c.sensor_id]
            out.append(ChunkIn(c.sensor_id, c.t0_s, c.fs_hz, [a.axis for a in s.axes], c.samples, c.sequence,
                               c.flags, c.gap_samples, s.location))
    n = acq.backend.counters.notes
    notes = [f"{path}: the file backend resampled {n['median_step_s']:.6g} s median steps "
             f"({n['min_step_s']:.6g}..{n['max_step_s']:.6g} s, {n['gaps']} gaps) onto {n['resampled_to_hz']:.6g} Hz "
             f"(clock offset up to {n['max_clock_offset_samples']:.3g} samples)"] if "median_step_s" in n else []
    notes += getattr(acq.backend, "problems", [])
    if acq.unknown_channels:
        notes.append(f"{path}: channels not in the sensors file, ignored: {sorted(acq.unknown_channels)}")
    return analyze_chunks(out, settings, str(path), notes, comp_settings=comp_settings)


def _refuse_low_rate(report, args):
    low = [n for n, c in report["channels"].items() if c["din4150_2"]["verdict"] == "not evaluated"]
    if low and not args.allow_low_rate and report["sample_rate_hz"] >= din45669_1.MIN_SAMPLE_RATE_HZ:
        raise RecordError(f"{args.input}: channel {low[0]!r}: KB_F could not be evaluated at "
                          f"{report['sample_rate_hz']:.6g} Hz (its weighted signal is not finite)")
    if low and not args.allow_low_rate:
        raise RecordError(f"{args.input}: channel {low[0]!r}: sample rate {report['sample_rate_hz']:.6g} Hz is below the "
                          "200 Hz DIN 45669-1 needs, KB_F cannot be evaluated; --allow-low-rate gives PPV, frequency "
                          "and VdB only")
    return report


def run(args, progress=None) -> dict:
    """The report of ``railvib analyze``'s options ``args`` (its parser's namespace); ``progress``: the
    stream of a large bag's progress bar (None: quiet)."""
    settings = EvaluationSettings(line=args.line, location=args.location, duration=args.duration, area=args.area,
                                  period=args.period, source=args.source, cycles=args.cycles,
                                  trains_per_hour=args.trains_per_hour, frequency_method=args.frequency_method,
                                  edition=args.edition, train_kind=args.train_kind,
                                  uncertainty_rule=not args.strict_a_u)
    if args.indicative_kb and not args.allow_low_rate:
        raise RecordError("--indicative-kb: applies with --allow-low-rate (records below 200 Hz)")
    cs = comparator_settings(settings, vehicles=parse_vehicles(args.vehicles), nominal_speed_kmh=args.nominal_speed_kmh,
                             time_zone=args.time_zone, working_range=args.working_range,
                             indicative_kb=args.indicative_kb)
    if args.input.is_dir() or args.input.suffix.lower() in (".yaml", ".yml"):
        ignored = [o for o, v in (("--plot", args.plot), ("--ppv-highpass-hz", args.ppv_highpass_hz),
                                  ("--ppv-band-limit", getattr(args, "ppv_band_limit", False)),
                                  ("--locations", getattr(args, "locations", None)),
                                  ("--scale", args.scale), ("--unit", args.unit != "m/s")) if v]
        if ignored:
            raise RecordError(f"{args.input}: {', '.join(ignored)} apply to CSV and WAV records, not to bags or "
                              "sensors files" + (" (their sensors carry their own locations)" if "--locations"
                                                 in ignored else ""))
        if args.input.is_dir():
            site = None
            if args.site is not None:
                from railvib.prediction.site import load_site
                site = load_site(args.site)
            return _refuse_low_rate(analyze_bag(args.input, settings, cs, site, progress), args)
        return _refuse_low_rate(analyze_device_file(args.input, settings, cs), args)
    if args.site is not None:
        raise RecordError(f"{args.input}: --site applies to a bag (its recorded /railvib/forces), not to a CSV or "
                          "WAV record")
    record = read_record(args.input, args.unit, args.scale)
    peak = np.abs(record.v_m_s).max(axis=1) if record.v_m_s.size else np.zeros(0)
    if peak.size and peak.max() > MAX_COMPUTABLE_M_S:  # beyond any velocity, and their squares overflow
        k = int(np.argmax(peak))
        raise RecordError(f"{args.input}: channel {record.channels[k]!r}: values up to {_short(float(peak[k]))} m/s: not "
                          f"a velocity (a ground or building vibration stays far below {MAX_PLAUSIBLE_PPV_M_S:g} m/s); "
                          "check the file's columns and unit")
    forces = force_columns(record.channels)
    if forces:
        raise RecordError(f"{args.input}: column{'s' if len(forces) > 1 else ''} {', '.join(forces[:4])}"
                          f"{' ...' if len(forces) > 4 else ''} {'say' if len(forces) > 1 else 'says'} force [N], "
                          "not velocity: expected time [s] and velocity columns in m/s (or --unit mm/s); forces are "
                          "for railvib predict --forces, a drop-weight test for railvib mobility")
    if args.ppv_highpass_hz is not None and args.ppv_highpass_hz >= record.fs_hz / 2:
        raise RecordError(f"--ppv-highpass-hz {args.ppv_highpass_hz:g}: expected below half the sample rate of "
                          f"{args.input} ({record.fs_hz / 2:g} Hz)")
    groups = triaxial_groups(record.channels)
    results = analyze_record(record.v_m_s, record.fs_hz, record.channels, record.t0_s, args.ppv_highpass_hz,
                             vector_groups=groups, allow_low_rate=True, indicative_kb=args.indicative_kb,
                             ppv_band_limit=getattr(args, "ppv_band_limit", False) and record.fs_hz >= 200.0)
    pvs = results.pop("_pvs", {})
    from dataclasses import replace
    where = parse_locations(args.locations, record.channels) if getattr(args, "locations", None) else {}
    channels = {name: evaluate(results[name], replace(settings, location=where.get(name, settings.location)),
                               record.v_m_s[i], record.fs_hz)
                for i, name in enumerate(record.channels)}
    _not_judged_axes(channels, where)
    warnings = []
    if record.fs_hz < din45669_1.MIN_SAMPLE_RATE_HZ and args.indicative_kb:
        warnings.append(f"{args.input}: sample rate {record.fs_hz:.6g} Hz is below the 200 Hz DIN 45669-1 needs: KB "
                        f"values {din45669_1.INDICATIVE_NOTE}, band-limited below "
                        f"{din45669_1.INDICATIVE_LOWPASS_FRACTION * record.fs_hz:g} Hz")
        dev = 0.0
    elif record.fs_hz < din45669_1.MIN_SAMPLE_RATE_HZ:
        warnings.append(f"{args.input}: sample rate {record.fs_hz:.6g} Hz is below the 200 Hz DIN 45669-1 needs: "
                        "KB_F (DIN 4150-2) not evaluated; PPV, dominant frequency and VdB only")
        dev = 0.0
    else:
        dev = din45669_1.max_deviation(record.fs_hz, din45669_1.F_O_HZ)
    if dev > 0.01:
        warnings.append(f"sample rate {record.fs_hz:g} Hz: the digital KB weighting deviates from DIN 45669-1 "
                        f"by up to {dev * 100:.1f} % below 80 Hz (use >= 1 kHz for 1 % accuracy)")
    report = {"input": str(args.input), "sample_rate_hz": record.fs_hz, "duration_s": record.v_m_s.shape[1] / record.fs_hz,
              "settings": settings_dict(settings), "channels": channels,
              "worst": worst({k: c for k, c in channels.items() if c["din4150_3"]["utilisation"] is not None} or channels),
              "peak_vector_sum_mm_s": {g.replace("+", ","): v * 1e3 for g, v in pvs.items()},
              "warnings": (record.problems or []) + warnings + plausibility_warnings(
                  channels, str(args.input), "(for mm/s: --unit mm/s)" if args.unit == "m/s" and
                  args.input.suffix.lower() == ".csv" else "(--scale is m/s per full scale)" if args.scale else "")
              + dead_channel_warnings(record.v_m_s, record.channels, str(args.input))
              + quiet_floor_warnings(record.v_m_s, record.fs_hz, record.channels, str(args.input),
                                     "(--unit mm/s reads the file as mm/s: a file in m/s needs no --unit)"
                                     if args.unit == "mm/s" else "(--scale is m/s per full scale)" if args.scale
                                     else "")}
    _refuse_low_rate(report, args)
    report["passages"] = record_passages(record, cs, locations=where)
    report["din45672_2_classes"] = passage_class_averages(report["passages"])
    if args.plot:
        from railvib.plots import analyze_figure
        analyze_figure(args.plot, record, report, settings)
        print(f"railvib analyze: figures written to {args.plot}", file=sys.stderr)
    return report
