"""The comparison core: chunks of every sensor → metrics, DIN 4150 alarms, passages.

Everything runs on the sample clock (chunk stamps), so a live run and a replay as fast as
possible give the same events. Per sensor a :class:`~railvib.signal.meter.VibrationMeter`
carries the metrics; per sensor axis two :class:`~railvib.monitoring.episodes.Episode`:

- DIN 4150-3: the chunk's peak |v| against the guideline value at the local dominant frequency
  (the half cycle that holds the peak, with up to 1 s of history; a half cycle still rising at the
  chunk's end: the sine its flank follows, so an exceedance is judged in its own chunk
  (:mod:`railvib.signal.frequency`); unknown → the lowest value);
- DIN 4150-2: the chunk's KB_Fmax against A_u (WARNING: "KB_FTr decides") and, for the general
  rules, A_o (ALARM); for rail traffic at night a KB_F above 0.6 (ALARM: investigate the cause).

DIN 4150-3 per axis: the sensor's location (its sensors file, or the chunk's frame_id) and which axis
is vertical (``vertical_axis`` of the sensors file; default z) decide which axes are judged
(:func:`din4150_3_axes`): at the foundation every axis by the foundation curve; on the top floor
the horizontal axes by the top-floor value (the vertical axis is not judged by it); on a floor slab
the vertical axis by 20 mm/s (the horizontal axes are not judged by it). The configured duration
(short-term / long-term) applies; where DIN 4150-3 gives no long-term value (foundation, floor
slab) the sensor is judged by the short-term values and a note says so. Alarm levels (fractions of
the guideline value, increasing, with a minimum duration above a level) come from the settings
and the per-sensor overrides (:mod:`railvib.monitoring.alarm_rules`).

DIN 4150-2 over real time: every complete 30 s cycle of a sensor goes into its
:class:`~railvib.monitoring.periods.PeriodAssessor` (``time_zone``); the verdict of a period
(day 06–22, night 22–06 local time) is produced when it ends (:meth:`Comparator.take_periods`).
With ``period = "clock"`` the live thresholds are those of the period in force at the sample time.
Below 200 Hz the KB values are indicative (:data:`~railvib.standards.din45669_1.INDICATIVE_NOTE`),
and every output says so.

Interval records (online): the maxima of every ``interval_s`` per axis — PPV and the frequency at
that peak, KB_Fmax, the largest 1 s VdB — from the metrics intervals (:meth:`Comparator.take_intervals`).

Passages: a sensor is active from the first chunk with KB_F above ``onset_kb`` or |v| above
``onset_ppv_m_s`` until both have stayed below half of that for ``passage_hold_s``; a passage
spans the union of active sensors and reports the measured PPV and KB_Fmax per sensor axis.
Each sensor buffers its samples from ``pre_roll_s`` before it became active until it is quiet
again (at most ``max_passage_s``); when the passage closes, these segments give the speed and the
vehicle from the axle-impact train (:mod:`railvib.monitoring.axle_speed`, the layouts of
``vehicles``), or say why not (method ``nominal``, "no vehicle matched"), and the DIN 45672-2 values
of every axis (:func:`railvib.standards.din45672_2.evaluate_passage` in ``working_range``: T1/T2/T3,
interval r.m.s., v_E, L_vE, third octaves) — once per passage, when it has ended, not per chunk.

Bad chunks: NaN/Inf (FLAG_INVALID) are excluded (the meter skips them); lost chunks are counted by
the one continuity core (:mod:`railvib.monitoring.continuity`: sequence jumps within a driver run,
and across a driver restart the chunks missing from the sample clock); a duplicate (same run_id and
sequence) is counted and not judged again; a changed sample rate restarts that sensor's meter and is
reported.
"""
from __future__ import annotations

import dataclasses
import datetime
import itertools
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from railvib.acquisition.chunker import FLAG_GAP, FLAG_INVALID
from railvib.evaluation import EvaluationSettings, ppv_limit_m_s
from railvib.monitoring import axle_speed
from railvib.monitoring.continuity import StreamContinuity
from railvib.monitoring import periods
from railvib.monitoring.alarm_rules import AlarmRule
from railvib.monitoring.episodes import ALARM, WARNING, Episode, set_levels
from railvib.signal.meter import VibrationMeter
from railvib.signal.frequency import peak_half_cycle
from railvib.standards import din4150_2, din4150_3, din45669_1, din45672_2

LOCATIONS = ("foundation", "top_floor", "floor_slab")


@dataclass
class ChunkIn:
    """A sensor chunk as the comparator needs it (from a VibrationChunk or a bag)."""
    sensor_id: str
    t0_s: float
    fs_hz: float
    axes: list
    samples: np.ndarray      # [n_axes, n] m/s
    sequence: int
    flags: int = 0
    gap_samples: int = 0
    location: str = ""       # DIN 4150-3 location of the sensor (the chunk's frame_id), "" = default
    run_id: int = 0          # driver run (VibrationChunk.run_id; 0 = unknown)


class ChunkColumns:
    """Chunks as columns (e.g. one batch of a bag), the sequence :meth:`Comparator.process_many`
    takes like a list of :class:`ChunkIn`: ``columns[i]`` makes chunk i's ChunkIn when asked for,
    so offline the quiet chunks of a clean run are never made one by one. Every column is a list,
    one entry per chunk, with ChunkIn's field names (``axes`` entries: tuples; ``samples``
    entries: [n_axes, n] arrays [m/s])."""

    FIELDS = ("sensor_id", "t0_s", "fs_hz", "axes", "samples", "sequence", "flags", "gap_samples", "location",
              "run_id")

    def __init__(self, **columns):
        missing = [f for f in self.FIELDS if f not in columns]
        if missing:
            raise ValueError(f"ChunkColumns: missing columns {missing}")
        n = {len(v) for v in columns.values()}
        if len(n) > 1:
            raise ValueError(f"ChunkColumns: columns of different lengths {sorted(n)}")
        for f in self.FIELDS:
            setattr(self, f, columns[f])

    def __len__(self) -> int:
        return len(self.sensor_id)

    def array(self, name: str, dtype) -> np.ndarray:
        """A numeric column as an array (made once)."""
        key = ("_array", name)
        got = self.__dict__.get(key)
        if got is None:
            got = self.__dict__[key] = np.asarray(getattr(self, name), dtype=dtype)
        return got

    def lengths(self) -> np.ndarray:
        """Samples per axis of every chunk (made once)."""
        got = self.__dict__.get("_lengths")
        if got is None:
            got = self.__dict__["_lengths"] = np.array([x.shape[1] for x in self.samples], dtype=np.int64)
        return got

    def __getitem__(self, i: int) -> ChunkIn:
        return ChunkIn(self.sensor_id[i], self.t0_s[i], self.fs_hz[i], list(self.axes[i]), self.samples[i],
                       self.sequence[i], self.flags[i], self.gap_samples[i], self.location[i], self.run_id[i])

    def __iter__(self):
        return (self[i] for i in range(len(self)))


@dataclass
class AlarmOut:
    severity: int
    episode_id: int
    t_s: float
    standard: str
    clause: str
    sensor_id: str
    axis: str
    quantity: str
    value: float
    limit: float
    frequency_hz: float
    passage_id: str
    text: str
    level: float = 1.0       # the alarm level crossed, fraction of the limit [-]


@dataclass
class MetricsOut:
    sensor_id: str
    t_start_s: float
    t_end_s: float
    axes: list               # list of dicts per axis (AxisMetrics fields)
    din4150_3_class: str = ""
    din4150_2_class: str = ""
    period: str = ""         # DIN 4150-2 period whose limits are in force: day | night
    kb_note: str = ""        # "" or din45669_1.INDICATIVE_NOTE
    running: object = None   # the running assessment period so far (periods.PeriodVerdict) or None


@dataclass
class PeriodOut:
    """The DIN 4150-2 verdict of one sensor over one assessment period (see periods.PeriodVerdict)."""
    sensor_id: str
    verdict: periods.PeriodVerdict
    din4150_2_class: str
    kb_note: str = ""

    def as_dict(self) -> dict:
        """JSON form (``analyze --json`` ``periods``; NaN → None)."""
        v = self.verdict
        num = (lambda x: None if x is None or not math.isfinite(x) else float(x))  # noqa: E731
        return {"sensor_id": self.sensor_id, "period": v.period, "date": v.date, "start_s": v.start_s,
                "end_s": v.end_s, "complete": v.complete, "coverage": v.coverage, "class": self.din4150_2_class,
                "limits": v.limits, "overall": v.overall, "kb_note": self.kb_note,
                "axes": {a: {"kb_fmax": num(v.kb_fmax[a]), "kb_ftm": num(getattr(v, "kb_ftm", {}).get(a, math.nan)),
                             "kb_ftr": num(v.kb_ftr[a]), "verdict": v.verdict[a], "reason": v.reason[a],
                             "investigate": bool(v.investigate[a])} for a in v.kb_fmax}}


@dataclass
class PassageOut:
    """A closed passage: times [s] (sample clock), per sensor axis (sensor_id, axis, ppv_m_s,
    kb_fmax), and what the axle-impact train says: vehicle ("" if none matched), vehicle_score [-],
    speed [m/s] and its standard uncertainty [m/s] (NaN if unknown), speed_method
    (axle_spacing | nominal | unknown) and speed_note (why there is no estimate)."""
    passage_id: str
    t_start_s: float
    t_end_s: float
    sensors: list            # (sensor_id, axis, ppv_m_s, kb_fmax)
    vehicle: str = ""
    vehicle_score: float = math.nan
    speed_m_s: float = math.nan
    speed_uncertainty_m_s: float = math.nan
    speed_method: str = axle_speed.UNKNOWN
    speed_note: str = ""
    vdb: dict = field(default_factory=dict)   # "<sensor>/<axis>" → VdB of the passage's buffered samples [dB]
    din45672_2: dict = field(default_factory=dict)  # "<sensor>/<axis>" → passage_din45672_2_axes() of its samples
    kb_note: str = ""                         # "" or din45669_1.INDICATIVE_NOTE (a sensor below 200 Hz)

    def speed_dict(self) -> dict:
        """The passage as JSON (NaN → None; speeds also in km/h): the ``analyze --json`` form."""
        def num(x, k=1.0):
            return None if x is None or not math.isfinite(x) else float(x) * k
        return {"passage_id": self.passage_id, "start_s": self.t_start_s, "end_s": self.t_end_s,
                "t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
                "vehicle": self.vehicle, "vehicle_score": num(self.vehicle_score),
                "speed_kmh": num(self.speed_m_s, 3.6), "speed_uncertainty_kmh": num(self.speed_uncertainty_m_s, 3.6),
                "speed_method": self.speed_method, "speed_note": self.speed_note,
                "sensors": [list(r) for r in self.sensors],
                "vdb": {k: num(v) for k, v in self.vdb.items()}, "din45672_2": self.din45672_2,
                "kb_note": self.kb_note}


@dataclass
class SensorStats:
    chunks: int = 0
    samples: int = 0
    lost_chunks: int = 0             # lost_in_transport + lost_across_restarts
    lost_in_transport: int = 0       # sequence jumps within a driver run
    lost_across_restarts: int = 0    # from the sample clock across driver restarts
    restarts: int = 0
    duplicates: int = 0              # same run_id and sequence again: not judged
    invalid_chunks: int = 0
    gap_chunks: int = 0
    rate_changes: int = 0
    fs_hz: float = 0.0
    kb_valid: bool = True
    notes: list = field(default_factory=list)


@dataclass(frozen=True)
class SensorOptions:
    """What the sensors file says about one sensor: its DIN 4150-3 location ("" = the chunk's
    frame_id), its vertical axis (None: z if it has one; "" = none, every axis horizontal)."""
    location: str = ""
    vertical_axis: str | None = None


@dataclass
class ComparatorSettings:
    evaluation: EvaluationSettings = field(default_factory=EvaluationSettings)
    warning_fraction: float = 0.8
    clear_fraction: float = 0.7
    hold_s: float = 2.0
    metrics_period_s: float = 1.0
    onset_kb: float = din4150_2.CYCLE_THRESHOLD
    onset_ppv_m_s: float = 0.3e-3
    passage_hold_s: float = 2.0
    campaign: str = "railvib"
    vehicles: tuple | None = None          # vehicle ids for the speed estimate (None: all in config/vehicles; (): none)
    speed: axle_speed.SpeedSettings = field(default_factory=axle_speed.SpeedSettings)
    pre_roll_s: float = 1.0                # samples kept before a sensor becomes active [s]
    max_passage_s: float = 60.0            # longest sensor segment buffered for the estimate [s]
    estimate_in_process: bool = True       # False: the caller runs Comparator.estimate (e.g. in a thread)
    sensor_options: dict = field(default_factory=dict)   # sensor id → SensorOptions (from the sensors files)
    alarm: AlarmRule | None = None         # DIN 4150-3 alarm levels (None: warning_fraction and 1.0)
    alarm_overrides: dict = field(default_factory=dict)  # sensor id → AlarmRule
    period_mode: str = "fixed"             # fixed: evaluation.period | clock: the period at the sample time
    time_zone: str = "UTC"                 # IANA zone of the DIN 4150-2 day/night periods
    holidays: tuple = ()                   # ISO dates weighted like Sundays
    din45672_2: bool = True                # DIN 45672-2 values of each passage
    working_range: str = "railway"         # DIN 45669-1 working range of the DIN 45672-2 values
    interval_s: float = 60.0               # interval records (online) [s], 5 s to 20 min
    indicative_kb: bool = True             # 50-200 Hz: an indicative KB_F (flagged) instead of none
    indicative_kb_alarms: bool = False     # an indicative KB_F raises DIN 4150-2 alarms only when asked

    def __post_init__(self):
        periods.zone(self.time_zone)     # ValueError naming the zone
        if self.period_mode not in ("fixed", "clock"):
            raise ValueError(f"period mode {self.period_mode!r}: expected fixed or clock")
        if self.working_range not in din45669_1.WORKING_RANGES_HZ:
            raise ValueError(f"working_range {self.working_range!r}: expected "
                             + " or ".join(din45669_1.WORKING_RANGES_HZ))
        check_interval(self.interval_s)


MIN_INTERVAL_S, MAX_INTERVAL_S = 5.0, 1200.0   #: interval records: 5 s to 20 min
PREVIEW_MIN_S = 1.0 / 60.0   #: shortest preview interval (at most 60 previews per second and sensor) [s]


def check_interval(x: float) -> float:
    """The interval of the interval records [s]; ValueError unless 5 s <= x <= 20 min."""
    if not (isinstance(x, (int, float)) and math.isfinite(x) and MIN_INTERVAL_S <= x <= MAX_INTERVAL_S):
        raise ValueError(f"interval_s {x!r}: expected {MIN_INTERVAL_S:g} s to {MAX_INTERVAL_S:g} s (20 min)")
    return float(x)


#: what the output says about an axis DIN 4150-3 does not judge at that location
NOT_JUDGED_TOP_FLOOR = "top floor: DIN 4150-3 judges the horizontal axes; the vertical axis is not judged by it"
NOT_JUDGED_FLOOR_SLAB = "floor slab: DIN 4150-3 judges the vertical axis (20 mm/s); horizontal axes are not judged by it"
NO_VERTICAL_AXIS = "no vertical axis known (sensors file: vertical_axis)"


def vertical_axis_of(axes, vertical_axis=None):
    """The vertical axis among ``axes``: ``vertical_axis`` if given ("" = none), else z if present."""
    if vertical_axis is None:
        return "z" if "z" in axes else None
    return vertical_axis if vertical_axis in axes else None


def din4150_3_axes(location: str, axes, vertical_axis=None) -> dict:
    """DIN 4150-3 per axis: axis → "" (judged against the guideline of ``location``) or the note
    why it is not judged there. Foundation: every axis; top floor: the horizontal axes; floor slab:
    the vertical axis."""
    vert = vertical_axis_of(list(axes), vertical_axis)
    out = {}
    for a in axes:
        if location == "top_floor":
            out[a] = NOT_JUDGED_TOP_FLOOR if a == vert else ""
        elif location == "floor_slab":
            out[a] = "" if a == vert else (NOT_JUDGED_FLOOR_SLAB if vert is not None
                                           else NOT_JUDGED_FLOOR_SLAB + "; " + NO_VERTICAL_AXIS)
        else:
            out[a] = ""
    return out


def passage_din45672_2_axes(v_m_s, fs_hz: float, working_range: str = "railway") -> list[dict]:
    """DIN 45672-2 values of every axis (row) of one sensor's passage record v [n_axes, n] [m/s],
    evaluated together (:func:`railvib.standards.din45672_2.evaluate_passages`), in JSON form:
    durations [s], velocities [m/s], levels [dB re 5e-8 m/s], third octaves by nominal centre [Hz];
    below the rate the working range needs: ``evaluated`` False and the note saying so."""
    f_o = din45669_1.WORKING_RANGES_HZ[working_range][1]
    if fs_hz < 2 * f_o:
        return [{"evaluated": False, "working_range": working_range,
                 "note": f"DIN 45672-2 not evaluated: the {working_range} working range (up to {f_o:g} Hz) needs a "
                         f"sample rate of at least {2 * f_o:g} Hz, the sensor has {fs_hz:g} Hz"} for _ in v_m_s]
    num = (lambda x: float(x) if math.isfinite(x) else None)  # noqa: E731
    return [{"evaluated": True, "working_range": working_range, "reference": e.reference,
             "t1_s": e.t1_s, "t2_s": e.t2_s, "t3_s": e.t3_s, "rms_t1_m_s": e.rms_t1_m_s, "rms_t2_m_s": e.rms_t2_m_s,
             "rms_t3_m_s": e.rms_t3_m_s, "v_e_m_s": e.v_e_m_s, "l_ve_db": num(e.l_ve_db),
             "v_fmax_m_s": e.v_fmax_m_s, "l_vfmax_db": num(e.l_vfmax_db),
             "third_octave_interval_db": {str(k): num(v) for k, v in e.third_octave_interval_db.items()},
             "third_octave_max_db": {str(k): num(v) for k, v in e.third_octave_max_db.items()}, "note": ""}
            for e in din45672_2.evaluate_passages(v_m_s, fs_hz, working_range)]


def _segment(ss, items) -> axle_speed.SensorSegment:
    """The buffered chunks [(t0, samples)] of a sensor on one sample grid (gaps filled with 0)."""
    t0 = items[0][0]
    fs = ss.fs_hz
    pos = [int(round((t - t0) * fs)) for t, _ in items]
    n = max(p + x.shape[1] for p, (_, x) in zip(pos, items))
    out = np.zeros((len(ss.axes), n))
    filled = np.zeros(n, dtype=bool)
    for p, (_, x) in zip(pos, items):
        out[:, p:p + x.shape[1]] = x
        filled[p:p + x.shape[1]] = True
    seg = axle_speed.SensorSegment(ss.sensor_id, t0, fs, out, int(n - filled.sum()))
    return seg


class _SensorState:
    def __init__(self, sensor_id, axes, fs_hz, t0_s, s: ComparatorSettings, location: str = "", episode_ids=None):
        self.sensor_id, self.axes, self.fs_hz = sensor_id, list(axes), fs_hz
        self.s = s
        opt = s.sensor_options.get(sensor_id, SensorOptions())
        location = opt.location or location
        ev = s.evaluation
        self.notes3 = []
        loc = location if location in LOCATIONS else ev.location
        try:
            din4150_3.guideline_mm_s(10.0, ev.line, loc, ev.duration)
            duration = ev.duration
        except ValueError as exc:      # e.g. long-term at the foundation: no value in DIN 4150-3 (1999)
            self.notes3.append(f"{sensor_id}: {str(exc).split('; ')[0]}; judged by the short-term values")
            duration = "short_term"
        if (loc, duration) != (ev.location, ev.duration):
            ev = dataclasses.replace(ev, location=loc, duration=duration)
        self.evaluation = ev
        self.vertical_axis = vertical_axis_of(self.axes, opt.vertical_axis)
        self.judge3 = din4150_3_axes(ev.location, self.axes, opt.vertical_axis)   # axis → "" | why not judged
        if ev.location == "floor_slab" and ev.line == 3:
            self.notes3.append(din4150_3.FLOOR_SLAB_LINE_3_NOTE)
        self.min_ppv_limit = min(ppv_limit_m_s(f, ev) for f in (1.0, 10.0, 50.0, 100.0))
        groups = [tuple(a for a in ("x", "y", "z"))] if {"x", "y", "z"} <= set(self.axes) else []
        self.meter = VibrationMeter(fs_hz, self.axes, t0_s, allow_low_rate=True, vector_groups=groups,
                                    indicative_kb=s.indicative_kb)
        self.kb_note = din45669_1.INDICATIVE_NOTE if self.meter.kb_indicative else ""
        self.t_next = t0_s                                # sample time expected next
        self.recent = []                                  # last chunks (≥ 1 s) for the frequency estimate
        self.open3 = {}   # axis → (|v| [m/s], samples from it to the chunk's end) of the last chunk's peak whose half cycle went on
        self.recent_n = 0
        rule = s.alarm_overrides.get(sensor_id) or s.alarm or AlarmRule(
            (s.warning_fraction, 1.0) if s.warning_fraction < 1 else (1.0,))
        self.rule = rule
        self.ep3 = {a: Episode(clear_fraction=s.clear_fraction, hold_s=s.hold_s, levels=rule.levels,
                               min_duration_s=rule.min_duration_s, ids=episode_ids) for a in axes}
        self.ep2 = {a: Episode(clear_fraction=s.clear_fraction, hold_s=s.hold_s,
                               min_duration_s=rule.min_duration_s, ids=episode_ids) for a in axes}
        self.period, self.period_end_s = None, -math.inf
        self.set_period(ev.period if s.period_mode == "fixed" else self._clock_period(t0_s))
        self.interval_start = t0_s
        self.vms2 = np.full(len(self.axes), np.nan)      # largest 1 s mean square of the record (online)
        self.iv = None                                    # interval record being built (online)
        self.preview = None                               # (t_end, interval, peak, last, kb_f) being joined
        self.active = False
        self.quiet_since = None
        self.passage_end = None
        self.passage_ppv = np.zeros(len(axes))
        self.passage_kb = np.zeros(len(axes))
        self.pre = deque()                                # (t0, samples) of the last pre_roll_s
        self.pre_n = 0
        self.capture = None                               # (t0, samples) since pre_roll_s before active
        self.capture_n = 0
        self.capture_truncated = False                    # the passage outlasted max_passage_s
        self.capture_gap = False                          # samples missing (lost, invalid, device gap)
        self.capture_start_missed = False                 # too little clean stream before the onset

    def _clock_period(self, t_s: float) -> str:
        """The DIN 4150-2 period at UTC time t_s [s] in the settings' time zone; remembers its end."""
        tz = periods.zone(self.s.time_zone)
        period, _date, start = periods.period_of(t_s, tz)
        end = start + datetime.timedelta(hours=16 if period == "day" else 8)
        self.period_end_s = end.timestamp()
        return period

    def follow_clock(self, t_s: float) -> None:
        """period = clock: switch the DIN 4150-2 thresholds when the sample time enters a new period."""
        if self.s.period_mode == "clock" and t_s >= self.period_end_s:
            self.set_period(self._clock_period(t_s))

    def set_period(self, period: str) -> None:
        """DIN 4150-2 thresholds of ``period`` (day | night) for the live episodes."""
        if period == self.period:
            return
        ev = self.evaluation = dataclasses.replace(self.evaluation, period=period)
        self.period = period
        lim2 = self.lim2 = din4150_2.limits(ev.area, ev.period, ev.source)
        if ev.source == "general":     # A_u: WARNING (KB_FTr decides), A_o: ALARM
            self.lim2_value, self.lim2_name, max_sev = lim2.a_o, "A_o", ALARM
        elif ev.period == "night":     # rail at night: KB_F above 0.6 asks to investigate
            self.lim2_value, self.lim2_name, max_sev = din4150_2.RAIL_NIGHT_INVESTIGATE, "night investigation value", ALARM
        else:                          # rail by day: A_o is no criterion; A_u advisory only
            self.lim2_value, self.lim2_name, max_sev = lim2.a_u, "A_u", WARNING
        self.kb_warn = lim2.a_u
        w = min(lim2.a_u / self.lim2_value, 1.0)
        for ep in self.ep2.values():
            set_levels(ep, (w, 1.0) if w < 1 else (1.0,), max_sev)

    def history(self) -> np.ndarray:
        """Samples of the recent chunks [n_axes, n] (up to about 1 s)."""
        if not self.recent:
            return np.zeros((len(self.axes), 0))
        return np.concatenate(self.recent, axis=1)

    def remember(self, samples):
        self.recent.append(samples)
        self.recent_n += samples.shape[1]
        while self.recent_n - self.recent[0].shape[1] >= self.fs_hz:
            self.recent_n -= self.recent.pop(0).shape[1]

    def forget(self):
        """A hole in the stream: no frequency history, no pre-roll; a passage being buffered has a gap."""
        self.recent, self.recent_n = [], 0
        self.open3 = {}
        self.pre.clear()
        self.pre_n = 0
        if self.capture is not None:
            self.capture_gap = True


class _RunColumns:
    """The header fields of one sensor's chunks (positions ``idxs``) as arrays, for finding its clean runs."""

    def __init__(self, chunks, idxs):
        if isinstance(chunks, ChunkColumns):
            ix = np.asarray(idxs, dtype=np.intp)
            self.t0, self.fs = chunks.array("t0_s", float)[ix], chunks.array("fs_hz", float)[ix]
            self.flags, self.n = chunks.array("flags", np.int64)[ix], chunks.lengths()[ix]
            self.gap = chunks.array("gap_samples", np.int64)[ix]
            run_id, seq, samples, axes = chunks.run_id, chunks.sequence, chunks.samples, chunks.axes
            self.run_id, self.sequence = [run_id[i] for i in idxs], [seq[i] for i in idxs]
            self.samples, self.axes = [samples[i] for i in idxs], [tuple(axes[i]) for i in idxs]
            return
        cs = [chunks[i] for i in idxs]
        self.samples, self.axes = [c.samples for c in cs], [tuple(c.axes) for c in cs]
        self.t0 = np.array([c.t0_s for c in cs], dtype=float)
        self.fs = np.array([c.fs_hz for c in cs], dtype=float)
        self.flags = np.array([c.flags for c in cs], dtype=np.int64)
        self.n = np.array([x.shape[1] for x in self.samples], dtype=np.int64)
        self.gap, self.run_id, self.sequence = [c.gap_samples for c in cs], [c.run_id for c in cs], \
            [c.sequence for c in cs]

    def continuing(self, k: int, n: int, fs_hz: float, window: int = 512) -> int:
        """How many chunks after position k extend its run: ``n`` samples at ``fs_hz`` each, no
        invalid or gap flag, each starting within half a sample of where the one before ended."""
        m, total = 0, len(self.t0)
        while k + 1 + m < total:
            a, b = k + 1 + m, min(k + 1 + m + window, total)
            ok = ((self.n[a:b] == n) & (self.fs[a:b] == fs_hz) & ((self.flags[a:b] & (FLAG_INVALID | FLAG_GAP)) == 0)
                  & (np.abs(self.t0[a:b] - (self.t0[a - 1:b - 1] + n / self.fs[a - 1:b - 1])) * self.fs[a:b] < 0.5))
            if not ok.all():
                return m + int(np.argmin(ok))
            m += b - a
        return m

    def all_next(self, cont: StreamContinuity, sel: slice) -> bool:
        """Whether the chunks at ``sel`` are each the next of the stream's latest driver run (then
        counting them at once changes nothing that counting them one by one would not)."""
        run = cont._latest
        if run is None or run.last_seq is None:
            return False
        rid, seq = self.run_id[sel], self.sequence[sel]
        s0 = int(seq[0])
        return (all(int(r) == run.run_id for r in rid) and s0 == run.last_seq + 1
                and all(int(x) == s0 + q for q, x in enumerate(seq)))


class _QuietMask:
    """Which chunks of a clean run need judging one by one: those above a gate (DIN 4150-3, DIN 4150-2,
    passage onset) or at a DIN 4150-2 period change (``period_mode`` clock). The others, while the
    sensor is at rest (:meth:`Comparator._at_rest`), leave every episode and passage as they were."""

    def __init__(self, comp: "Comparator", ss: _SensorState, peaks, kbs, t0_s, n: int):
        """``peaks``, ``kbs``: the run's per-chunk maxima [chunk, axis]; ``t0_s``: its chunks' start
        times [s]; ``n``: samples per chunk."""
        self.comp, self.ss = comp, ss
        self.t0 = t0_s
        self.pk = peaks.max(axis=1)
        self.kb = kbs.max(axis=1) if kbs is not None else None
        s = comp.s
        self.loud = (self.pk > s.onset_ppv_m_s) | (self.kb > s.onset_kb if self.kb is not None else False)
        # chunks that refill both the frequency history (1 s) and the pre-roll
        self.keep = max(1, math.ceil(max(ss.fs_hz, s.pre_roll_s * ss.fs_hz) / n))

    def next_event(self, j: int) -> int:
        """The first position from j on that needs judging (len(run) if none)."""
        ss, s = self.ss, self.comp.s
        hot = self.loud[j:] | (self.pk[j:] > ss.rule.levels[0] * ss.min_ppv_limit)
        if self.kb is not None:
            hot |= self.kb[j:] > s.warning_fraction * ss.kb_warn
        if s.period_mode == "clock":
            hot |= self.t0[j:] >= ss.period_end_s
        return j + int(np.argmax(hot)) if hot.any() else len(self.t0)


class Comparator:
    def __init__(self, settings: ComparatorSettings | None = None, known_sensors=None, emit_metrics: bool = True):
        """``emit_metrics=False`` (offline analysis) skips the periodic metrics; alarms and passages
        do not depend on them."""
        self.s = settings or ComparatorSettings()
        self.emit_metrics = emit_metrics
        self.known = set(known_sensors) if known_sensors else None
        self.sensors: dict[str, _SensorState] = {}
        self.stats: dict[str, SensorStats] = {}
        self.continuity: dict[str, StreamContinuity] = {}
        self.unknown: dict[str, int] = {}
        self.episode_ids = itertools.count(1)  # the alarm episodes of this comparator, numbered from 1
        self._passage = None          # (id, t_start)
        self._passage_count = 0
        self._active: set[str] = set()  # sensors active in the open passage
        self._ended: dict = {}          # sensor → (end, ppv, kb) of its last activity
        ev = self.s.evaluation
        self.lim2 = din4150_2.limits(ev.area, ev.period, ev.source)  # of the configured period
        # axle layouts for the speed estimate (ConfigError naming the file if one is bad)
        self.layouts = [] if self.s.vehicles == () else axle_speed.load_layouts(self.s.vehicles)
        self._buffering = bool(self.layouts) or self.s.din45672_2   # keep each passage's samples
        self.assessors: dict[str, periods.PeriodAssessor] = {}     # sensor → DIN 4150-2 periods
        self._periods: list[PeriodOut] = []
        self._intervals: list[MetricsOut] = []
        self._previews: list = []
        self._onsets: list = []        # (passage_id, t_start_s) of passages opened (snapshot triggers)

    def take_onsets(self) -> list:
        """(passage_id, start time [s]) of the passages opened since the last call."""
        out, self._onsets = self._onsets, []
        return out

    def take_periods(self) -> list[PeriodOut]:
        """The DIN 4150-2 verdicts of the periods that ended since the last call."""
        out, self._periods = self._periods, []
        return out

    def take_intervals(self) -> list[MetricsOut]:
        """The interval records (every ``interval_s``, online) completed since the last call."""
        out, self._intervals = self._intervals, []
        return out

    def take_previews(self) -> list:
        """(sensor_id, t_end_s, interval_s, peak [m/s], last sample [m/s], KB_F) of every chunk judged
        since the last call (online only): the VibrationPreview content."""
        out, self._previews = self._previews, []
        return out

    def running_periods(self) -> list[PeriodOut]:
        """The running period of every sensor so far (``complete`` False)."""
        out = []
        for sid, a in self.assessors.items():
            v = a.current()
            if v is not None:
                ss = self.sensors.get(sid)
                out.append(PeriodOut(sid, v, self._class2(ss, v.period), ss.kb_note if ss else ""))
        return out

    def _class2(self, ss, period) -> str:
        ev = dataclasses.replace(ss.evaluation if ss else self.s.evaluation, period=period)
        return ev.din4150_2_class

    def _preview(self, ss: _SensorState, t_end, dur, pk, last) -> None:
        """One preview per chunk, chunks shorter than 1/60 s joined (at most 60 previews/s per sensor)."""
        if ss.preview is not None and abs(ss.preview[0] - (t_end - dur)) < 0.5 / ss.fs_hz:
            t_prev, d_prev, pk_prev, _l, _k = ss.preview
            ss.preview = (t_end, d_prev + dur, np.maximum(pk_prev, pk), last, ss.meter.kb_f_now)
        else:
            ss.preview = (t_end, dur, pk.copy(), last, ss.meter.kb_f_now)
        if ss.preview[1] >= PREVIEW_MIN_S - 0.5 / ss.fs_hz:
            self._previews.append((ss.sensor_id, *ss.preview))
            ss.preview = None

    def _cycles(self, ss: _SensorState, n_before: int, k_before: int) -> None:
        """The 30 s cycles the last feed completed → the sensor's PeriodAssessor."""
        m = ss.meter
        new = m.cycle_maxima[k_before:]
        if not new or not m.kb_valid:
            return
        a = self.assessors.get(ss.sensor_id)
        if a is None:
            a = self.assessors[ss.sensor_id] = periods.PeriodAssessor(
                self.s.time_zone, self.s.evaluation.area, self.s.evaluation.source, self.s.holidays)
        L = m._cycle_len
        last = m.n_seen // L            # cycles [0, last) have ended; the new ones are the last len(new)
        for j, x in enumerate(new):
            idx = last - len(new) + j
            for v in a.add_cycle(m.t0_s + idx * L / m.fs_hz, {ax: float(x[i]) for i, ax in enumerate(ss.axes)}):
                self._periods.append(PeriodOut(ss.sensor_id, v, self._class2(ss, v.period), ss.kb_note))

    # ------------------------------------------------------------------------------------------
    def process(self, c: ChunkIn):
        """Feed one chunk; returns (alarms, metrics, passages) produced by it."""
        return self.process_many([c])

    def process_many(self, chunks):
        """Feed chunks in the order they arrived (any sensors, interleaved); returns what
        ``process`` would have returned for each, concatenated in that order.

        Offline (``emit_metrics=False``) consecutive clean chunks of a sensor are fed to its meter
        as one block; the per-chunk judgement (episodes, activity) uses each chunk's own maxima, and
        the passages, which join all sensors, are decided afterwards in the original chunk order —
        so the result is the same as chunk by chunk, only faster. While a sensor is at rest (no
        episode, not active) its chunks below every gate are passed over in bulk: they would change
        only the frequency history and the pre-roll. ``chunks``: a list of ChunkIn or a
        :class:`ChunkColumns` (a ChunkIn made only for the chunks judged one by one). Offline the
        episodes are numbered sensor by sensor within a call (``analyze`` renumbers them by time).
        """
        per_chunk = [None] * len(chunks)      # (alarms, passage transition) of each chunk
        metrics = []
        by_sensor: dict[str, list[int]] = {}
        sids = chunks.sensor_id if isinstance(chunks, ChunkColumns) else [c.sensor_id for c in chunks]
        for i, sid in enumerate(sids):
            by_sensor.setdefault(sid, []).append(i)
        for idxs in by_sensor.values():
            self._sensor_chunks(chunks, idxs, per_chunk, metrics)
        alarms, passages = [], []
        for item in per_chunk:
            if item is None:
                continue
            a_list, trans = item
            pid = self._passage[0] if self._passage else ""
            for a in a_list:
                a.passage_id = pid
            alarms += a_list
            if trans is not None:
                passages += self._apply_transition(*trans)
        return alarms, metrics, passages

    # ------------------------------------------------------------------------------------------
    def _prepare(self, c: ChunkIn):
        """Bookkeeping of the first chunk of a run: state, stats, gaps; None if the chunk is not judged."""
        if self.known is not None and c.sensor_id not in self.known:
            self.unknown[c.sensor_id] = self.unknown.get(c.sensor_id, 0) + 1
            return None
        st = self.stats.setdefault(c.sensor_id, SensorStats())
        if not self._account(st, c):
            return None
        ss = self.sensors.get(c.sensor_id)
        if ss is not None and (abs(c.fs_hz - ss.fs_hz) > 1e-6 * ss.fs_hz or list(c.axes) != ss.axes):
            st.rate_changes += 1
            st.notes.append(f"sample rate / axes changed at t = {c.t0_s:.3f} s: {ss.fs_hz:g} Hz {ss.axes} → "
                            f"{c.fs_hz:g} Hz {list(c.axes)}; metrics restarted")
            ss = None
        if ss is None:
            ss = self.sensors[c.sensor_id] = _SensorState(c.sensor_id, c.axes, c.fs_hz, c.t0_s, self.s, c.location,
                                                              self.episode_ids)
            st.fs_hz, st.kb_valid = c.fs_hz, ss.meter.kb_valid
            st.notes += [n for n in ss.notes3 if n not in st.notes]
            if not ss.meter.kb_valid:
                st.notes.append(f"sample rate {c.fs_hz:g} Hz is below 200 Hz: DIN 45669-1 / DIN 4150-2 "
                                "(KB_F) not evaluated; PPV and VdB only")
            elif ss.kb_note:
                st.notes.append(f"sample rate {c.fs_hz:g} Hz is below 200 Hz: KB_F {ss.kb_note}, band-limited "
                                f"below {din45669_1.INDICATIVE_LOWPASS_FRACTION * c.fs_hz:g} Hz")
        n = c.samples.shape[1]
        # gaps: lost chunks, or samples missing on the device, leave the meter a hole to skip
        missing = int(round((c.t0_s - ss.t_next) * c.fs_hz))
        if missing > 0:
            ss.meter.skip(missing)
            ss.forget()
            st.gap_chunks += 1
        elif c.flags & FLAG_GAP:
            st.gap_chunks += 1
        ss.t_next = c.t0_s + n / c.fs_hz
        if c.flags & FLAG_INVALID or not np.isfinite(c.samples).all():
            st.invalid_chunks += 1
            ss.meter.skip(n)
            ss.forget()
            return None
        return ss

    def _account(self, st: SensorStats, c: ChunkIn) -> bool:
        """Count the chunk in its sensor's continuity; False for a duplicate."""
        cont = self.continuity.setdefault(c.sensor_id, StreamContinuity())
        st.chunks += 1
        kind = cont.add(c.run_id, c.sequence, c.t0_s, c.samples.shape[1], c.fs_hz, c.flags, c.gap_samples)
        if kind == "next":
            st.samples += c.samples.shape[1]
            return True
        s = cont.summary()
        st.lost_in_transport, st.lost_across_restarts = s["lost_in_transport"], s["lost_across_restarts"]
        st.lost_chunks = st.lost_in_transport + st.lost_across_restarts
        st.restarts, st.duplicates = s["restarts"], s["duplicates"]
        if kind == "duplicate":
            return False
        st.samples += c.samples.shape[1]
        return True

    def _sensor_chunks(self, chunks, idxs, per_chunk, metrics):
        """One sensor's chunks (positions ``idxs`` in ``chunks``): live one by one; offline each
        clean run fed to the meter at once, and its quiet stretches passed over (:meth:`_pass_quiet`)."""
        offline = not self.emit_metrics
        cols = _RunColumns(chunks, idxs) if offline and len(idxs) > 1 else None
        k = 0
        while k < len(idxs):
            c = chunks[idxs[k]]
            ss = self._prepare(c)
            if ss is None:
                k += 1
                continue
            n = c.samples.shape[1]
            if cols is not None:
                m, block = self._clean_run(ss, c, chunks, idxs, k, n, cols)
                run = idxs[k:k + 1 + m]
            else:
                run, block = idxs[k:k + 1], c.samples
            n_before, k_before = ss.meter.n_seen, len(ss.meter.cycle_maxima)
            ss.meter.feed(block, check=False, segment=n)
            peaks = ss.meter.segment_peak
            kbs = ss.meter.segment_kb_fmax if ss.meter.kb_valid else None
            quiet = (_QuietMask(self, ss, peaks, kbs, cols.t0[k:k + len(run)], n)
                     if cols is not None and len(run) > 1 else None)
            j = 0
            while j < len(run):
                if quiet is not None and self._at_rest(ss):
                    e = quiet.next_event(j)
                    if e > j:
                        tail = range(k + max(j, e - quiet.keep), k + e)   # positions in cols
                        self._pass_quiet(ss, [(float(cols.t0[q]), cols.samples[q]) for q in tail])
                        j = e
                        continue
                i = run[j]
                d = chunks[i]
                t_end = d.t0_s + n / d.fs_hz
                pk, kb = peaks[j], (kbs[j] if kbs is not None else None)
                ss.follow_clock(d.t0_s)
                alarms = self._check_limits(ss, d, t_end, pk, kb)
                per_chunk[i] = (alarms, self._buffer(ss, d, self._sensor_passage(ss, d, t_end, pk, kb)))
                if self.emit_metrics:
                    self._preview(ss, t_end, n / d.fs_hz, pk, d.samples[:, -1])
                    if t_end - ss.interval_start >= self.s.metrics_period_s - 0.5 / d.fs_hz:
                        metrics.append(self._metrics(ss, t_end))
                ss.remember(d.samples)
                j += 1
            self._cycles(ss, n_before, k_before)
            k += len(run)

    def _clean_run(self, ss: _SensorState, c: ChunkIn, chunks, idxs, k: int, n: int, cols: "_RunColumns"):
        """The chunks after c = chunks[idxs[k]] that continue its clean run (:meth:`_RunColumns.continuing`,
        the same axes, finite samples): their count m, counted in the sensor's continuity as chunk by
        chunk would, and the samples of the run with c [n_axes, (1 + m)·n]."""
        m = cols.continuing(k, n, ss.fs_hz)
        if m:
            axes = tuple(ss.axes)
            m = next((q for q in range(m) if cols.axes[k + 1 + q] != axes), m)
        if not m:
            return 0, c.samples
        block = np.concatenate(cols.samples[k:k + 1 + m], axis=1)
        fin = np.isfinite(block.reshape(len(axes), 1 + m, n)).all(axis=(0, 2))
        if not fin.all():                 # the first chunk with a NaN or Inf ends the run
            m = int(np.argmin(fin)) - 1
            block = block[:, :(1 + m) * n]
            if not m:
                return 0, c.samples
        st, cont = self.stats[c.sensor_id], self.continuity[c.sensor_id]
        sel = slice(k + 1, k + 1 + m)
        if cols.all_next(cont, sel):
            cont.add_many(cols.run_id[sel], cols.sequence[sel], cols.t0[sel], cols.n[sel], cols.fs[sel],
                          cols.flags[sel], cols.gap[sel])
            st.chunks += m
            st.samples += m * n
        else:
            for i in idxs[sel]:
                self._account(st, chunks[i])
        ss.t_next = float(cols.t0[k + m]) + n / float(cols.fs[k + m])
        return m, block

    def _at_rest(self, ss: _SensorState) -> bool:
        """No episode running and the sensor not active: a quiet chunk changes nothing but the history."""
        return not ss.active and not ss.open3 and not any(e.level for e in ss.ep3.values()) and \
            not any(e.level for e in ss.ep2.values())

    def _pass_quiet(self, ss: _SensorState, tail) -> None:
        """A stretch of quiet chunks of a sensor at rest (no alarm, no activity, no period change):
        only the frequency history and the pre-roll move on; ``tail`` are its last chunks as
        (t0 [s], samples), enough to fill both (the earlier ones would have left them anyway)."""
        for item in tail:
            if self._buffering:
                self._pre_push(ss, item)
            ss.remember(item[1])

    def _pre_push(self, ss: _SensorState, item) -> None:
        """One chunk (t0, samples) into the pre-roll: the last ``pre_roll_s`` of samples (and the chunk
        that crosses it)."""
        ss.pre.append(item)
        ss.pre_n += item[1].shape[1]
        while ss.pre and ss.pre_n - ss.pre[0][1].shape[1] >= self.s.pre_roll_s * ss.fs_hz:
            ss.pre_n -= ss.pre.popleft()[1].shape[1]

    # ------------------------------------------------------------------------------------------
    def _check_limits(self, ss: _SensorState, c: ChunkIn, t_end, pk, kb) -> list[AlarmOut]:
        """Episodes of one chunk; the passage id is filled in by process_many."""
        ev = ss.evaluation
        out = []
        gate3 = ss.rule.levels[0] * ss.min_ppv_limit
        if pk.max() > gate3 or ss.open3 or any(e.level for e in ss.ep3.values()):
            hist = ss.history()
            h = hist.shape[1]
            absv = np.abs(c.samples)
            n = c.samples.shape[1]
            for i, axis in enumerate(ss.axes):
                held = ss.open3.pop(axis, None)
                if ss.judge3[axis] or not (pk[i] > gate3 or ss.ep3[axis].level or held):
                    continue
                k_pk = int(np.argmax(absv[i]))
                x = np.concatenate([hist[i], c.samples[i]])
                value = float(pk[i])
                f, ended = peak_half_cycle(x, h + k_pk, c.fs_hz)
                limit = ppv_limit_m_s(f, ev)

                def first_above(thr, row=i):
                    return c.t0_s + int(np.argmax(absv[row] > thr)) / c.fs_hz
                if held is not None and held[1] < h:
                    # the last chunk's peak, whose half cycle went on past its end: judged again
                    # with the samples since (the whole half cycle, or more of it)
                    k_held = h - 1 - held[1]
                    f_held, ended_held = peak_half_cycle(x, k_held, c.fs_hz)
                    limit_held = ppv_limit_m_s(f_held, ev)
                    if held[0] * limit > value * limit_held:
                        value, f, limit, ended, k_pk = held[0], f_held, limit_held, ended_held, k_held - h

                        def first_above(thr, row=i, k=k_held, xa=np.abs(x)):
                            below = np.flatnonzero(xa[:k] <= thr)
                            return c.t0_s + ((below[-1] + 1 if below.size else k) - h) / c.fs_hz
                if not ended:   # the peak's half cycle goes on: judge it again with the next chunk
                    ss.open3[axis] = (value, n - 1 - k_pk)
                for e in ss.ep3[axis].update(c.t0_s, t_end, value, limit, f, first_above):
                    out.append(self._alarm(e, "DIN 4150-3", ev.din4150_3_class, ss, axis, "ppv", ""))
        judge2 = kb is not None and (self.s.indicative_kb_alarms or not ss.meter.kb_indicative)
        if judge2 and (kb.max() > self.s.warning_fraction * ss.kb_warn or any(e.level for e in ss.ep2.values())):
            for i, axis in enumerate(ss.axes):
                for e in ss.ep2[axis].update(c.t0_s, t_end, float(kb[i]), ss.lim2_value, math.nan):
                    out.append(self._alarm(e, "DIN 4150-2", ev.din4150_2_class, ss, axis, "kb_f", "",
                                           ss.lim2_name))
        return out

    def _sensor_passage(self, ss: _SensorState, c: ChunkIn, t_end, pk, kb):
        """A sensor's own activity: ('on', sensor, t0) / ('off', sensor, end, ppv, kb) / None."""
        kb_max = float(kb.max()) if kb is not None else 0.0
        pk_max = float(pk.max())
        loud = kb_max > self.s.onset_kb or pk_max > self.s.onset_ppv_m_s
        calm = kb_max <= 0.5 * self.s.onset_kb and pk_max <= 0.5 * self.s.onset_ppv_m_s
        trans = None
        if loud and not ss.active:
            ss.active, ss.quiet_since = True, None
            ss.passage_ppv = np.zeros(len(ss.axes))
            ss.passage_kb = np.zeros(len(ss.axes))
            trans = ("on", ss.sensor_id, c.t0_s)
        if ss.active:
            ss.passage_ppv = np.maximum(ss.passage_ppv, pk)
            ss.passage_kb = np.fmax(ss.passage_kb, kb) if kb is not None else np.full(len(ss.axes), np.nan)
            if calm:
                ss.quiet_since = ss.quiet_since if ss.quiet_since is not None else c.t0_s
                if t_end - ss.quiet_since >= self.s.passage_hold_s:
                    ss.active = False
                    trans = ("off", ss.sensor_id, ss.quiet_since, ss.passage_ppv.copy(), ss.passage_kb.copy())
            else:
                ss.quiet_since = None
        return trans

    def _buffer(self, ss: _SensorState, d: ChunkIn, trans):
        """Keep the sensor's samples around its activity; an 'off' transition gets the segment."""
        if not self._buffering:
            return trans
        n = d.samples.shape[1]
        item = (d.t0_s, d.samples)
        if ss.capture is None:
            if trans is not None and trans[0] == "on":
                # the first impacts may precede the onset chunk: without (half) the pre-roll of clean
                # stream before it (a sensor that just started, a gap) the train may miss its head
                ss.capture_start_missed = ss.pre_n < 0.5 * self.s.pre_roll_s * ss.fs_hz
                ss.capture = list(ss.pre) + [item]
                ss.capture_n = ss.pre_n + n
                ss.capture_truncated = False
                ss.capture_gap = bool(d.flags & FLAG_GAP)
                ss.pre.clear()
                ss.pre_n = 0
            else:
                self._pre_push(ss, item)
            return trans
        if ss.capture_n + n <= self.s.max_passage_s * ss.fs_hz:
            ss.capture.append(item)
            ss.capture_n += n
        else:
            ss.capture_truncated = True
        if d.flags & FLAG_GAP:
            ss.capture_gap = True
        if trans is not None and trans[0] == "off":
            seg = _segment(ss, ss.capture)
            seg.truncated = ss.capture_truncated
            seg.start_missed = ss.capture_start_missed
            if ss.capture_gap:
                seg.gap_samples = max(seg.gap_samples, 1)
            ss.capture, ss.capture_n = None, 0
            return (*trans, seg)
        return trans

    def estimate(self, p: PassageOut) -> PassageOut:
        """Fill the speed and vehicle of a closed passage from its sensors' segments (once)."""
        segs = getattr(p, "_segments", None)
        if segs is None:
            return p
        p._segments = None
        p.vdb = self._segment_vdb(segs)
        if self.s.din45672_2:
            p.din45672_2 = self._segment_din45672_2(segs)
        if not self.layouts:
            return p
        if not segs:
            p.speed_method, p.speed_note = axle_speed.NOMINAL, "no sensor segment buffered"
            p.speed_m_s = self.s.speed.nominal_speed_m_s
            return p
        if any(sg.truncated for sg in segs):
            p.speed_method = axle_speed.NOMINAL
            p.speed_note = f"passage longer than the {self.s.max_passage_s:g} s buffered for the speed estimate"
            p.speed_m_s = self.s.speed.nominal_speed_m_s
            return p
        e = axle_speed.estimate_speed(segs, self.layouts, self.s.speed)
        p.vehicle, p.vehicle_score, p.speed_m_s = e.vehicle, e.vehicle_score, e.speed_m_s
        p.speed_uncertainty_m_s, p.speed_method, p.speed_note = e.speed_uncertainty_m_s, e.speed_method, e.note
        return p

    def _segment_din45672_2(self, segs) -> dict:
        """DIN 45672-2 of each axis of the passage's buffered segments (passage_din45672_2_axes)."""
        out = {}
        for sg in segs:
            axes = self.sensors[sg.sensor_id].axes if sg.sensor_id in self.sensors else []
            if not axes or sg.samples.shape[-1] < 2:
                continue
            try:
                rows = passage_din45672_2_axes(sg.samples[:len(axes)], sg.fs_hz, self.s.working_range)
            except ValueError as exc:
                rows = [{"evaluated": False, "working_range": self.s.working_range, "note": f"DIN 45672-2: {exc}"}
                        for _ in axes]
            extra = []
            if sg.truncated:
                extra.append(f"passage longer than the {self.s.max_passage_s:g} s buffered: T3 is its first "
                             f"{self.s.max_passage_s:g} s")
            if sg.gap_samples:
                extra.append("samples missing in the passage (filled with 0)")
            for a, r in zip(axes, rows):
                if extra:
                    r["note"] = "; ".join([x for x in (r.get("note"), *extra) if x])
                out[f"{sg.sensor_id}/{a}"] = r
        return out

    def _segment_vdb(self, segs) -> dict:
        """VdB of each axis of the passage's buffered segments, by the same meter as every other
        metric (railvib.monitoring.passage_compare.metrics_of: 1 s r.m.s. re 1 µin/s, the maximum
        over complete windows); NaN for a segment shorter than 1 s."""
        from railvib.monitoring.passage_compare import metrics_of
        out = {}
        for sg in segs:
            axes = self.sensors[sg.sensor_id].axes if sg.sensor_id in self.sensors else []
            names = [f"{sg.sensor_id}/{a}" for a in axes]
            if not names or sg.samples.shape[-1] < 2:
                continue
            for name, m in metrics_of(sg.samples, sg.fs_hz, names).items():
                out[name] = m["vdb"]
        return out

    def _apply_transition(self, kind, sensor_id, t, *peaks) -> list[PassageOut]:
        """The passages of all sensors together: open at the first sensor that becomes active, end
        when every active sensor has become quiet."""
        if kind == "on":
            self._active.add(sensor_id)
            if self._passage is None:
                self._passage_count += 1
                self._passage = (f"{self.s.campaign}-{t:.3f}-{self._passage_count:04d}", t)
                self._onsets.append(self._passage)
            return []
        self._active.discard(sensor_id)
        self._ended[sensor_id] = (t, *peaks)
        if self._passage is None or self._active:
            return []
        pid, t0 = self._passage
        rows, t1, segs = [], t0, []
        for sid, x in self.sensors.items():
            end = self._ended.get(sid)
            if end is not None and end[0] >= t0:
                t1 = max(t1, end[0])
                rows += [(sid, a, float(end[1][i]), float(end[2][i])) for i, a in enumerate(x.axes)]
                if len(end) > 3:
                    segs.append(end[3])
        self._ended.clear()
        self._passage = None
        p = PassageOut(pid, t0, t1, rows)
        notes = {self.sensors[r[0]].kb_note for r in rows if r[0] in self.sensors}
        p.kb_note = din45669_1.INDICATIVE_NOTE if din45669_1.INDICATIVE_NOTE in notes else ""
        if self._buffering:
            p._segments = segs
            if self.s.estimate_in_process:
                self.estimate(p)
        return [p]

    def _alarm(self, e, standard, clause, ss, axis, quantity, pid, limit_name="") -> AlarmOut:
        sev = {0: "INFO", 1: "WARNING", 2: "ALARM", 3: "CLEAR"}[e.severity]
        lvl = f"level {e.level * 100:g} %"
        if quantity == "ppv":
            f = f" at {e.frequency_hz:.1f} Hz" if math.isfinite(e.frequency_hz) else " (frequency unknown)"
            what = (f"PPV {e.value * 1e3:.2f} mm/s{f}, {lvl}: {e.limit * 1e3:.2f} mm/s"
                    if e.severity != 3 else f"PPV {e.value * 1e3:.2f} mm/s{f}, limit {e.limit * 1e3:.2f} mm/s")
        else:
            what = f"KB_F {e.value:.3f}, {'A_u' if e.level < 1 or e.severity == WARNING else limit_name} {e.limit:.3g}"
            if ss.kb_note:
                what += f" (KB {ss.kb_note})"
        if e.severity == 3:
            text = f"CLEAR {standard} {clause}: {ss.sensor_id}/{axis} back below; episode peak {what}"
        else:
            text = f"{sev} {standard} {clause}: {ss.sensor_id}/{axis} {what}"
        return AlarmOut(e.severity, e.episode_id, e.t_s, standard, clause, ss.sensor_id, axis, quantity,
                        e.value, e.limit, e.frequency_hz, pid, text, e.level)

    # ------------------------------------------------------------------------------------------
    def _metrics(self, ss: _SensorState, t_end) -> MetricsOut:
        """The metrics of the interval just ended (and, every ``interval_s``, an interval record)."""
        from railvib.standards import fta
        res, kb_int = ss.meter.take_interval()
        rec = ss.meter.results()
        vms2 = ss.meter.vms2_max.copy()          # this interval's largest 1 s mean square
        ss.meter.vms2_max[:] = np.nan            # (windows ending in the next interval count there)
        ss.vms2 = np.fmax(ss.vms2, vms2)
        running = self.assessors[ss.sensor_id].current() if ss.sensor_id in self.assessors else None
        vdb = (lambda x: float(fta.vdb(math.sqrt(x))) if np.isfinite(x) else math.nan)  # noqa: E731
        axes = []
        for i, a in enumerate(ss.axes):
            r = res[a]
            axes.append({
                "axis": a, "kb_f": rec[a].kb_f_now, "kb_fmax": float(kb_int[i]), "kb_ftm": rec[a].kb_ftm,
                "ppv": r.ppv_m_s, "dominant_frequency": r.dominant_frequency_hz,
                "frequency_method": r.frequency_method, "vdb_max": vdb(ss.vms2[i]), "vdb": vdb(vms2[i]),
                "ppv_limit": ppv_limit_m_s(r.dominant_frequency_hz, ss.evaluation) if not ss.judge3[a] else math.nan,
                "din4150_3_note": ss.judge3[a],
                "a_u": ss.lim2.a_u, "a_o": ss.lim2.a_o, "a_r": ss.lim2.a_r,
                "period_kb_fmax": running.kb_fmax.get(a, math.nan) if running else math.nan,
                "period_kb_ftr": running.kb_ftr.get(a, math.nan) if running else math.nan,
                "period_verdict": running.verdict.get(a, "") if running else ""})
        out = MetricsOut(ss.sensor_id, ss.interval_start, t_end, axes, ss.evaluation.din4150_3_class,
                         ss.evaluation.din4150_2_class, ss.period, ss.kb_note, running)
        ss.interval_start = t_end
        self._interval_record(ss, out)
        return out

    def _interval_record(self, ss: _SensorState, m: MetricsOut) -> None:
        """Fold a metrics interval into the interval record; emit it every ``interval_s``."""
        if ss.iv is None:
            ss.iv = dataclasses.replace(m, axes=[dict(a) for a in m.axes])
        else:
            for acc, a in zip(ss.iv.axes, m.axes):
                if a["ppv"] > acc["ppv"]:
                    for k in ("ppv", "dominant_frequency", "frequency_method", "ppv_limit"):
                        acc[k] = a[k]
                acc["kb_fmax"] = float(np.fmax(acc["kb_fmax"], a["kb_fmax"]))
                acc["vdb"] = float(np.fmax(acc["vdb"], a["vdb"]))
                for k in ("kb_f", "kb_ftm", "vdb_max", "a_u", "a_o", "a_r", "period_kb_fmax", "period_kb_ftr",
                          "period_verdict"):
                    acc[k] = a[k]
            ss.iv.t_end_s, ss.iv.period, ss.iv.running = m.t_end_s, m.period, m.running
            ss.iv.din4150_2_class = m.din4150_2_class
        if ss.iv.t_end_s - ss.iv.t_start_s >= self.s.interval_s - 0.5 / ss.fs_hz:
            self._intervals.append(ss.iv)
            ss.iv = None


