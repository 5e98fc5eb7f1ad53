"""Repair ranking over the defects of a line: which repair removes the most DIN 4150-3 exceedances
and the most DIN 4150-2 KB_FTr.

A line file (``config/lines/*.yaml``) lists the sites (each a site file with its defect, mobility
and receivers; the defect may be overridden by an inverted estimate with its interval), the traffic
per period (day 06–22, night 22–06: passages over each defect by vehicle, with a speed list or
range), the DIN 4150-2 area and source, and the repair options (the defect height set to a
residual: 0 mm removes the defect, ``Defect("none")``).

For every site, as it is and repaired, each (vehicle, speed) class is simulated once
(``railvib.physics.simulate_passage``; the forces serve every receiver through
``railvib.prediction.study.receiver_metrics``), in parallel processes. Per receiver:

* DIN 4150-3: exceedances per day = passages (day + night) whose PPV exceeds the guideline at
  their dominant frequency for the site's building line and the receiver's location;
* DIN 4150-2, per period: every passage is one 30 s cycle with KB_FTi = its KB_Fmax (a cycle
  ≤ 0.1 counts as 0), KB_FTr = sqrt((1/T_r) Σ 30 s · KB_FTi²), the verdict by the procedure
  (KB_Fmax the largest of the period's passages).

A site's worst receiver is the one with the most exceedances per day as it is, then the largest
KB_FTr/A_r (day or night). A repair's benefit is read there: exceedances removed per day and the
KB_FTr reduction by day and night; verdict changes (not met → met) are listed for every receiver.
Repairs are ranked by exceedances removed, then by the larger of the day and night KB_FTr
reductions. The passages of a vehicle are shared equally among its speeds.

    line: tram_line_4
    track: ballasted                                  # default for the sites (config/tracks)
    din4150_2: {area: residential, source: surface_tram}
    din4150_3: {duration: short_term}
    traffic:
      day:   [{vehicle: t2006, passages: 128, speeds_kmh: [20, 30, 40]}]
      night: [{vehicle: t2006, passages: 24, speed_range_kmh: [30, 50], speed_classes: 3}]
    repairs:
      replace_joint: {label: replace joint, residual_mm: 0}
      grind: {label: grind weld, residual_mm: 0.2}
    sites:
      - {file: ../sites/j12.yaml, repair: replace_joint}
      - file: ../sites/w7.yaml                      # relative to the line file, or a name in config/sites
        repair: grind
        estimate: {type: step_up, height_mm: 1.6, height_mm_low: 1.3, height_mm_high: 2.0}
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import os
import pathlib
import sys

from railvib.config import ConfigError, Fields, config_path, load_yaml
from railvib.prediction.study import STUDY_RATE_HZ, Case, receiver_metrics, simulate_case
from railvib.standards import din4150_2, din4150_3

PERIODS = ("day", "night")
#: the as-is defect, repaired, and the as-is defect at the ends of an estimate's interval
STATES = ("as_is", "repaired", "as_is_low", "as_is_high")
#: most passages a period can hold, one 30 s cycle each (day 1920, night 960)
MAX_PASSAGES = {p: int(din4150_2.REFERENCE_PERIOD_S[p] / din4150_2.CYCLE_S) for p in PERIODS}
DEFAULT_SPEED_CLASSES = 3
_ESTIMATE_KEYS = ("type", "height_mm", "height_mm_low", "height_mm_high", "length_mm",
                  "open_low", "open_high", "rms_residual_db")  # HeightEstimate.as_dict() and a length


@dataclasses.dataclass(frozen=True)
class TrafficClass:
    """Passages of one vehicle at one speed [m/s] in a period (may be a fraction: shares of a count)."""
    vehicle: str
    speed_m_s: float
    passages: float

    @property
    def key(self) -> tuple:
        return (self.vehicle, round(self.speed_m_s * 3.6, 6))


@dataclasses.dataclass(frozen=True)
class RepairOption:
    """A repair: the defect height becomes ``residual_m`` [m] (0: no defect left)."""
    name: str
    label: str
    residual_m: float


@dataclasses.dataclass(frozen=True)
class DefectState:
    """A defect as simulated: type, height [m], length [m] (type "none": plain track)."""
    kind: str
    height_m: float
    length_m: float

    def describe(self) -> str:
        return "none" if self.kind == "none" else f"{self.kind} {self.height_m * 1e3:g} mm"


@dataclasses.dataclass
class LineSite:
    """One site of a line: the site file, its defect as is (and at an interval's ends), the repair."""
    site: object                    # railvib.prediction.site.Site
    track: str
    defects: dict                   # {state: DefectState} for the states simulated
    repair: RepairOption
    defect_source: str              # "site file" | "estimate"


@dataclasses.dataclass
class Line:
    path: str
    name: str
    description: str
    area: str
    source: str
    duration: str
    traffic: dict                   # {period: tuple[TrafficClass]}
    repairs: dict                   # {name: RepairOption}
    sites: list                     # [LineSite]

    def classes(self) -> list[tuple]:
        """(vehicle, speed_kmh) of every traffic class of the day and the night, in order."""
        return list(dict.fromkeys(c.key for p in PERIODS for c in self.traffic[p]))

    def passages_per_day(self) -> float:
        return sum(c.passages for p in PERIODS for c in self.traffic[p])


# --------------------------------------------------------------------------- loading


def _resolve(value: str, base: pathlib.Path, folder: str) -> pathlib.Path:
    """A bare name → config/<folder>/NAME.yaml; a path → relative to the line file's folder."""
    p = pathlib.Path(value)
    if p.suffix in (".yaml", ".yml") or "/" in value:
        return p if p.is_absolute() else base / p
    return config_path(folder, value)


def _model_file(f: Fields, key: str, base: pathlib.Path, folder: str, default=None) -> str:
    """A vehicle/track of the line: a name in config/<folder> (returned as is) or a YAML path
    relative to the line file (returned resolved); ConfigError if there is no such file."""
    from railvib.config import available
    value = f.string(key) if default is None else f.string(key, default)
    p = _resolve(value, base, folder)
    if not p.is_file():
        raise ConfigError(f.path, f.name(key), f"a name in config/{folder} ({', '.join(available(folder))}) "
                          "or a YAML path", value, has_got=True)
    return value if p == config_path(folder, value) and "/" not in value else str(p)


def _numbers(f: Fields, key: str) -> list[float]:
    """A non-empty list of positive numbers, an error naming the element."""
    v = f.raw(key)
    if not isinstance(v, list) or not v:
        raise ConfigError(f.path, f.name(key), "a non-empty list of numbers", v, has_got=True)
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
            raise ConfigError(f.path, f"{f.name(key)}[{i}]", "a positive number", x, has_got=True)
    return [float(x) for x in v]


def _traffic(f: Fields, period: str, base: pathlib.Path) -> tuple:
    from railvib.physics import load_vehicle
    from railvib.physics.passage import MAX_SPEED_M_S
    classes = []
    items = [] if f.raw(period, None) is None else f.items(period)
    for t in items:
        t.reject_unknown(("vehicle", "passages", "speeds_kmh", "speed_range_kmh", "speed_classes"))
        vehicle = _model_file(t, "vehicle", base, "vehicles")
        load_vehicle(vehicle)  # its own errors name the vehicle file
        n = t.number("passages", nonnegative=True)
        if t.has("speeds_kmh") == t.has("speed_range_kmh"):
            raise ConfigError(t.path, t.name("speeds_kmh"), "either speeds_kmh (a list) or speed_range_kmh "
                              "([min, max]), not both or neither")
        if t.has("speeds_kmh"):
            if t.has("speed_classes"):
                raise ConfigError(t.path, t.name("speed_classes"), "speed_classes only with speed_range_kmh")
            speeds = list(dict.fromkeys(_numbers(t, "speeds_kmh")))
        else:
            lo_hi = _numbers(t, "speed_range_kmh")
            if len(lo_hi) != 2 or lo_hi[1] < lo_hi[0]:
                raise ConfigError(t.path, t.name("speed_range_kmh"), "[min, max] with min <= max",
                                  t.raw("speed_range_kmh"), has_got=True)
            k = t.integer("speed_classes", DEFAULT_SPEED_CLASSES, minimum=1)
            lo, hi = lo_hi
            if hi == lo:
                speeds = [lo]
            elif k == 1:
                speeds = [(lo + hi) / 2]
            else:
                speeds = [lo + (hi - lo) * i / (k - 1) for i in range(k)]
        for s in speeds:
            if s / 3.6 > MAX_SPEED_M_S:
                raise ConfigError(t.path, t.name("speeds_kmh" if t.has("speeds_kmh") else "speed_range_kmh"),
                                  f"speeds up to {MAX_SPEED_M_S * 3.6:g} km/h (the model's limit)", s, has_got=True)
        classes += [TrafficClass(vehicle, s / 3.6, n / len(speeds)) for s in speeds]
    total = sum(c.passages for c in classes)
    if total > MAX_PASSAGES[period] * (1 + 1e-12):
        raise ConfigError(f.path, f.name(period), f"at most {MAX_PASSAGES[period]} passages in the {period} "
                          f"(one 30 s cycle each fills the reference period)", total, has_got=True)
    return tuple(classes)


def _estimate(e: Fields, length_default: float) -> tuple[DefectState, float | None, float | None]:
    from railvib.physics import DEFECT_TYPES
    e.reject_unknown(_ESTIMATE_KEYS)
    kind = e.string("type", choices=[t for t in DEFECT_TYPES if t != "none"])
    h = e.number("height_mm", positive=True)
    bounds = []
    for key in ("height_mm_low", "height_mm_high"):
        v = e.raw(key, None)
        bounds.append(None if v is None else e.number(key, positive=True))
    lo, hi = bounds
    if lo is not None and lo > h:
        raise ConfigError(e.path, e.name("height_mm_low"), f"a bound <= height_mm ({h:g})", lo, has_got=True)
    if hi is not None and hi < h:
        raise ConfigError(e.path, e.name("height_mm_high"), f"a bound >= height_mm ({h:g})", hi, has_got=True)
    length = e.number("length_mm", length_default * 1e3, positive=True) * 1e-3
    return (DefectState(kind, h * 1e-3, length), None if lo is None else lo * 1e-3,
            None if hi is None else hi * 1e-3)


def _checked(state: DefectState, path, field: str) -> DefectState:
    from railvib.physics import Defect
    try:
        Defect(state.kind, state.height_m, state.length_m)
    except ValueError as exc:
        raise ConfigError(path, field, f"a defect the model takes ({exc})") from None
    return state


def load_line(path) -> Line:
    """Read and validate a line file; ConfigError naming the file and the field."""
    from railvib.physics.track import load_track
    from railvib.prediction.site import load_site
    path = pathlib.Path(path)
    base = path.parent
    f = Fields(load_yaml(path), path)
    f.reject_unknown(("line", "description", "track", "din4150_2", "din4150_3", "traffic", "repairs", "sites"))
    name = f.string("line")
    track = _model_file(f, "track", base, "tracks", "ballasted")
    load_track(track)
    d2 = f.mapping("din4150_2", {})
    d2.reject_unknown(("area", "source"))
    area = d2.string("area", "residential", choices=[a.value for a in din4150_2.Area])
    source = d2.string("source", "surface_tram", choices=[s.value for s in din4150_2.Source])
    d3 = f.mapping("din4150_3", {})
    d3.reject_unknown(("duration",))
    duration = d3.string("duration", "short_term", choices=[d.value for d in din4150_3.Duration])
    tr = f.mapping("traffic")
    tr.reject_unknown(PERIODS)
    traffic = {p: _traffic(tr, p, base) for p in PERIODS}
    rp = f.mapping("repairs")
    if not rp.data:
        raise ConfigError(path, "repairs", "at least one repair option {name: {label, residual_mm}}")
    repairs = {}
    for key in rp.data:
        o = rp.mapping(key)
        o.reject_unknown(("label", "residual_mm"))
        repairs[str(key)] = RepairOption(str(key), o.string("label", str(key)),
                                         o.number("residual_mm", 0.0, nonnegative=True) * 1e-3)
    entries = f.items("sites")
    if not entries:
        raise ConfigError(path, "sites", "a non-empty list of sites")
    sites, seen = [], {}
    for s in entries:
        s.reject_unknown(("file", "repair", "estimate", "track"))
        sf = _resolve(s.string("file"), base, "sites")
        if not sf.is_file():
            raise ConfigError(path, s.name("file"), "an existing site file (a path relative to the line file "
                              "or a name in config/sites)", s.string("file"), has_got=True)
        site = load_site(sf)
        if site.name in seen:
            raise ConfigError(path, s.name("file"), f"a site not listed before (site {site.name!r} is "
                              f"{seen[site.name]})", s.string("file"), has_got=True)
        seen[site.name] = s.name("file")
        for r in site.receivers:
            try:
                din4150_3.guideline_mm_s(10.0, site.line, r.location, duration)
            except ValueError as exc:
                raise ConfigError(path, "din4150_3.duration", f"a duration with a guideline at receiver "
                                  f"{r.name} of {sf} ({exc})") from None
        if s.has("repair"):
            option = repairs[s.string("repair", choices=list(repairs))]
        elif len(repairs) == 1:
            option = next(iter(repairs.values()))
        else:
            raise ConfigError(path, s.name("repair"), "one of the repair options " + ", ".join(repairs) +
                              " (missing; needed when the line has more than one)")
        strack = _model_file(s, "track", base, "tracks", track) if s.has("track") else track
        if s.has("track"):
            load_track(strack)
        d = site.defect
        lo = hi = None
        if s.has("estimate"):
            as_is, lo, hi = _estimate(s.mapping("estimate"), d["length_m"])
            as_is, src = _checked(as_is, path, s.name("estimate")), "estimate"
        else:
            as_is = _checked(DefectState(d["type"], d["height_m"], d["length_m"]), sf, "defect")
            src = "site file"
        if option.residual_m >= as_is.height_m:
            raise ConfigError(path, s.name("repair"), f"a repair whose residual ({option.residual_m * 1e3:g} mm) "
                              f"is below the defect's height ({as_is.height_m * 1e3:g} mm)", option.name, has_got=True)
        defects = {"as_is": as_is,
                   "repaired": DefectState("none", 0.0, 0.0) if option.residual_m == 0
                   else _checked(dataclasses.replace(as_is, height_m=option.residual_m), path, s.name("repair"))}
        if lo is not None:
            defects["as_is_low"] = _checked(dataclasses.replace(as_is, height_m=lo), path,
                                            s.name("estimate.height_mm_low"))
        if hi is not None:
            defects["as_is_high"] = _checked(dataclasses.replace(as_is, height_m=hi), path,
                                             s.name("estimate.height_mm_high"))
        sites.append(LineSite(site, strack, defects, option, src))
    return Line(str(path), name, f.string("description", ""), area, source, duration, traffic, repairs, sites)


# --------------------------------------------------------------------------- the standards per receiver


def kb_ftr_passages(kb_fmax: list, passages: list, period: str) -> float:
    """KB_FTr [-] of a period whose passages are one 30 s cycle each with KB_FTi = the passage's
    KB_Fmax: sqrt((1/T_r) Σ_k n_k · 30 s · KB_FTi,k²), a KB_FTi ≤ 0.1 counting as 0;
    ``kb_fmax[k]`` [-] of a class of ``passages[k]`` passages."""
    return din4150_2.kb_ftr([din4150_2.kb_ftm([k]) for k in kb_fmax],
                            [n * din4150_2.CYCLE_S for n in passages], period)


def period_assessment(kb_fmax: list, passages: list, period: str, area: str, source: str) -> dict:
    """DIN 4150-2 of a period at one receiver: KB_Fmax (largest passage), KB_FTr, the verdict."""
    used = [(k, n) for k, n in zip(kb_fmax, passages) if n > 0]
    kmax = max((k for k, _ in used), default=0.0)
    ftr = kb_ftr_passages([k for k, _ in used], [n for _, n in used], period)
    lim = din4150_2.limits(area, period, source)
    a = din4150_2.assess(kmax, ftr, lim, period=period, cycle_maxima=[k for k, _ in used])
    return {"kb_fmax": kmax, "kb_ftr": ftr, "a_u": lim.a_u, "a_r": lim.a_r, "verdict": a.verdict,
            "reason": a.reason, "investigate": a.investigate}


def exceeds(ppv_mm_s: float, frequency_hz: float, line: int, location: str, duration: str) -> tuple[bool, float]:
    """(PPV above the DIN 4150-3 guideline at its dominant frequency, the guideline [mm/s]); an
    unknown frequency takes the lowest guideline value (railvib.evaluation.ppv_limit_m_s)."""
    from railvib.evaluation import EvaluationSettings, ppv_limit_m_s
    limit_mm_s = ppv_limit_m_s(frequency_hz, EvaluationSettings(line=line, location=location,
                                                                duration=duration)) * 1e3
    return ppv_mm_s > limit_mm_s, limit_mm_s


def receiver_assessment(metrics: dict, traffic: dict, line: int, location: str, duration: str,
                        area: str, source: str, confidence: float = 0.9) -> dict:
    """DIN 4150-3 exceedances per day and DIN 4150-2 per period at one receiver.
    metrics: {(vehicle, speed_kmh): {ppv_mm_s, dominant_frequency_hz, kb_fmax[, samples]}};
    traffic: {period: [TrafficClass]}. With the interval's draws (``samples``) also
    ``exceedances_per_day_range`` [certain, possible]: the passages of the classes whose draws
    exceed the guideline in at least (1 + confidence)/2 of them (exceeded at the interval's low
    end), and in more than (1 − confidence)/2 (at its high end)."""
    exc = 0.0
    certain = possible = 0.0
    with_interval = all("samples" in metrics[c.key] for p in PERIODS for c in traffic[p])
    out = {}
    for p in PERIODS:
        kb, n = [], []
        for c in traffic[p]:
            m = metrics[c.key]
            over, _ = exceeds(m["ppv_mm_s"], m["dominant_frequency_hz"], line, location, duration)
            exc += c.passages if over else 0.0
            if with_interval:
                share = exceedance_share(m["samples"], line, location, duration)
                certain += c.passages if share >= (1 + confidence) / 2 else 0.0
                possible += c.passages if share > (1 - confidence) / 2 else 0.0
            kb.append(m["kb_fmax"])
            n.append(c.passages)
        out[p] = period_assessment(kb, n, p, area, source)
    out["exceedances_per_day"] = exc
    if with_interval:  # passages whose exceedance is certain (the interval's low end) and possible (its high end)
        out["exceedances_per_day_range"] = [certain, possible]
    return out


def exceedance_share(samples: dict, line: int, location: str, duration: str) -> float:
    """The share of an interval's draws (``samples``: ppv_mm_s, dominant_frequency_hz) above the
    DIN 4150-3 guideline at their own dominant frequency [-]."""
    over = [exceeds(p, f, line, location, duration)[0] for p, f in zip(samples["ppv_mm_s"],
                                                                         samples["dominant_frequency_hz"])]
    return sum(over) / len(over) if over else 0.0


# --------------------------------------------------------------------------- simulation


class SimulationError(RuntimeError):
    """A passage of the line could not be simulated (the message names it)."""


_WORKER_MOBILITIES: dict = {}


def _init_worker(mobilities):
    global _WORKER_MOBILITIES
    _WORKER_MOBILITIES = mobilities


def _metrics_of(case: Case, needs: list, mobilities: dict, samples: int = 0, confidence: float = 0.9) -> tuple:
    """Simulate ``case`` once; its metrics at the receivers of every (site, receivers) in ``needs``.
    ``samples`` > 0: also the interval's draws (railvib.prediction.uncertainty) of every receiver:
    ``ppv_mm_s_low``/``_high``, ``kb_fmax_low``/``_high`` and ``samples`` (per draw: ppv_mm_s,
    dominant_frequency_hz, kb_fmax)."""
    from railvib.physics import ConvergenceError, Defect
    try:
        if samples:
            from railvib.prediction import uncertainty as unc
            pi = unc.PassageInputs(case.vehicle, case.track, Defect(case.defect_type, case.height_m, case.length_m),
                                   case.speed_m_s)
            ens = unc.force_ensemble(pi, samples, 0, STUDY_RATE_HZ, workers=1)
            res = ens.nominal
        else:
            _, res = simulate_case(case)
    except (ValueError, ConvergenceError) as exc:
        raise SimulationError(f"{case.vehicle} at {case.speed_m_s * 3.6:g} km/h over "
                              f"{DefectState(case.defect_type, case.height_m, case.length_m).describe()}: "
                              f"{exc}") from None
    out = {}
    for i, receivers in needs:
        out[i] = receiver_metrics(mobilities[i], res, receivers)[0]
        if samples:
            iv = unc.propagate(ens, mobilities[i], confidence)
            for r in receivers:
                d = iv.samples[r]
                (out[i][r]["ppv_mm_s_low"], out[i][r]["ppv_mm_s_high"]) = iv.bounds(r, "ppv_mm_s")
                (out[i][r]["kb_fmax_low"], out[i][r]["kb_fmax_high"]) = iv.bounds(r, "kb_fmax")
                out[i][r]["samples"] = {k: [float(x) for x in d[k]] for k in ("ppv_mm_s", "dominant_frequency_hz",
                                                                              "kb_fmax")}
    return case, out


def _worker(case, needs, samples=0, confidence=0.9):
    return _metrics_of(case, needs, _WORKER_MOBILITIES, samples, confidence)


def _progress(done: int, total: int, stream):
    from railvib.progress import progress_line
    progress_line(done, total, stream, "repair", "passages simulated")


def plan(line: Line) -> dict:
    """The distinct passages to simulate: {Case: [(site index, state)]}; sites sharing a track
    and a defect state (e.g. every repair to 0 mm) share the simulation."""
    jobs: dict = {}
    for i, ls in enumerate(line.sites):
        for state, d in ls.defects.items():
            for vehicle, kmh in line.classes():
                case = Case(vehicle, ls.track, d.kind, d.height_m, d.length_m, kmh / 3.6)
                jobs.setdefault(case, []).append((i, state))
    return jobs


def simulate_line(line: Line, workers: int | None = None, progress="stderr", samples: int = 0,
                  confidence: float = 0.9) -> dict:
    """Metrics of every (site, state, class): {(site index, state): {(vehicle, kmh): {receiver: metrics}}};
    ``samples`` > 0: each class with its interval (:func:`_metrics_of`)."""
    jobs = plan(line)
    mobilities = {i: ls.site.prediction_mobility for i, ls in enumerate(line.sites)}
    receivers = {i: [r.name for r in ls.site.receivers] for i, ls in enumerate(line.sites)}
    out: dict = {(i, s): {} for i, ls in enumerate(line.sites) for s in ls.defects}
    total = len(jobs)
    workers = max(1, min(workers or os.cpu_count() or 1, total))

    def collect(case, per_site):
        for i, state in jobs[case]:
            out[(i, state)][(case.vehicle, round(case.speed_m_s * 3.6, 6))] = per_site[i]

    _progress(0, total, progress)
    done = 0
    needs = {c: [(i, receivers[i]) for i in dict.fromkeys(i for i, _ in v)] for c, v in jobs.items()}
    if workers == 1:
        for case in jobs:
            collect(*_metrics_of(case, needs[case], mobilities, samples, confidence))
            done += 1
            _progress(done, total, progress)
    else:
        with cf.ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                    initargs=(mobilities,)) as ex:
            futures = [ex.submit(_worker, c, needs[c], samples, confidence) for c in jobs]
            try:
                for fut in cf.as_completed(futures):
                    collect(*fut.result())
                    done += 1
                    _progress(done, total, progress)
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    return out


# --------------------------------------------------------------------------- ranking


def _receiver_table(line: Line, i: int, metrics: dict, confidence: float = 0.9) -> dict:
    ls = line.sites[i]
    return {r.name: receiver_assessment({k: v[r.name] for k, v in metrics.items()}, line.traffic, ls.site.line,
                                        r.location, line.duration, line.area, line.source, confidence)
            for r in ls.site.receivers}


def _severity(a: dict) -> tuple:
    return (a["exceedances_per_day"], max(a[p]["kb_ftr"] / a[p]["a_r"] for p in PERIODS))


def rank_repairs(line: Line, results: dict, confidence: float = 0.9) -> list[dict]:
    """One row per site (its repair), ranked: exceedances removed per day, then the larger of the
    day and night KB_FTr reductions (worst receiver; see module doc)."""
    rows = []
    for i, ls in enumerate(line.sites):
        tables = {s: _receiver_table(line, i, results[(i, s)], confidence) for s in ls.defects}
        before, after = tables["as_is"], tables["repaired"]
        worst = max(before, key=lambda r: _severity(before[r]))
        b, a = before[worst], after[worst]
        changes = [{"receiver": r, "period": p, "before": before[r][p]["verdict"], "after": after[r][p]["verdict"]}
                   for r in before for p in PERIODS if before[r][p]["verdict"] != after[r][p]["verdict"]]
        d = ls.defects["as_is"]
        interval = None
        if "as_is_low" in ls.defects or "as_is_high" in ls.defects:
            ends = [tables.get(s, {}).get(worst) for s in ("as_is_low", "as_is_high")]
            interval = {"height_mm_low": _mm(ls.defects.get("as_is_low")),
                        "height_mm_high": _mm(ls.defects.get("as_is_high")),
                        "exceedances_per_day_before": [None if e is None else e["exceedances_per_day"] for e in ends],
                        "kb_ftr_day_before": [None if e is None else e["day"]["kb_ftr"] for e in ends],
                        "kb_ftr_night_before": [None if e is None else e["night"]["kb_ftr"] for e in ends]}
        rows.append({
            "site": ls.site.name, "site_file": ls.site.path,
            "defect": {"type": d.kind, "height_mm": round(d.height_m * 1e3, 6), "length_mm": round(d.length_m * 1e3, 6),
                       "height_mm_low": _mm(ls.defects.get("as_is_low")),
                       "height_mm_high": _mm(ls.defects.get("as_is_high")), "source": ls.defect_source},
            "repair": {"name": ls.repair.name, "label": ls.repair.label,
                       "residual_mm": round(ls.repair.residual_m * 1e3, 6),
                       "defect_after": ls.defects["repaired"].describe()},
            "worst_receiver": worst,
            "exceedances_per_day_before": b["exceedances_per_day"],
            "exceedances_per_day_after": a["exceedances_per_day"],
            "exceedances_removed_per_day": b["exceedances_per_day"] - a["exceedances_per_day"],
            "kb_ftr_day_before": b["day"]["kb_ftr"], "kb_ftr_day_after": a["day"]["kb_ftr"],
            "kb_ftr_night_before": b["night"]["kb_ftr"], "kb_ftr_night_after": a["night"]["kb_ftr"],
            "kb_ftr_reduction_day": b["day"]["kb_ftr"] - a["day"]["kb_ftr"],
            "kb_ftr_reduction_night": b["night"]["kb_ftr"] - a["night"]["kb_ftr"],
            "din4150_2_day_before": b["day"]["verdict"], "din4150_2_day_after": a["day"]["verdict"],
            "din4150_2_night_before": b["night"]["verdict"], "din4150_2_night_after": a["night"]["verdict"],
            **_benefit(b, a),
            "verdict_changes": changes,
            "now_met": [c for c in changes if c["before"] == "not met" and c["after"] == "met"],
            "interval": interval,
            "receivers": {r: {"location": next(x.location for x in ls.site.receivers if x.name == r),
                              "before": before[r], "after": after[r]} for r in before},
        })
    rows.sort(key=lambda r: (-r["exceedances_removed_per_day"],
                             -max(r["kb_ftr_reduction_day"], r["kb_ftr_reduction_night"]), r["site"]))
    for k, r in enumerate(rows, 1):
        r["rank"] = k
    return rows


def _benefit(b: dict, a: dict) -> dict:
    """With the prediction's interval: the exceedances per day before and after as [certain,
    possible], those removed as [at least, at most], and ``benefit``: "certain" (some are removed
    whatever the inputs), "uncertain" (the removed ones lie inside the interval: removed with the
    central inputs or some plausible ones, not with all), "none"; without an interval: {}."""
    rb, ra = b.get("exceedances_per_day_range"), a.get("exceedances_per_day_range")
    if rb is None or ra is None:
        return {}
    removed = [max(0.0, rb[0] - ra[1]), max(0.0, rb[1] - ra[0])]
    return {"exceedances_per_day_before_range": rb, "exceedances_per_day_after_range": ra,
            "exceedances_removed_per_day_range": removed,
            "benefit": "certain" if removed[0] > 0 else "uncertain" if removed[1] > 0 else "none"}


def _mm(state):
    return None if state is None else round(state.height_m * 1e3, 6)


def passage_rows(line: Line, results: dict) -> list[dict]:
    """Per (site, state, vehicle, speed, receiver): PPV, dominant frequency, guideline, KB_Fmax, passages."""
    rows = []
    n = {p: {} for p in PERIODS}
    for p in PERIODS:
        for c in line.traffic[p]:
            n[p][c.key] = n[p].get(c.key, 0.0) + c.passages
    for i, ls in enumerate(line.sites):
        for state, d in ls.defects.items():
            for key in line.classes():
                per_rec = results[(i, state)][key]
                for r in ls.site.receivers:
                    m = per_rec[r.name]
                    over, lim = exceeds(m["ppv_mm_s"], m["dominant_frequency_hz"], ls.site.line, r.location,
                                        line.duration)
                    rows.append({"site": ls.site.name, "state": state, "defect": d.describe(), "vehicle": key[0],
                                 "speed_kmh": key[1], "receiver": r.name, "ppv_mm_s": m["ppv_mm_s"],
                                 "dominant_frequency_hz": m["dominant_frequency_hz"], "limit_mm_s": lim,
                                 "exceeded": over, "kb_fmax": m["kb_fmax"], "passages_day": n["day"].get(key, 0.0),
                                 "passages_night": n["night"].get(key, 0.0),
                                 **({"ppv_mm_s_low": m["ppv_mm_s_low"], "ppv_mm_s_high": m["ppv_mm_s_high"],
                                     "kb_fmax_low": m["kb_fmax_low"], "kb_fmax_high": m["kb_fmax_high"],
                                     "exceeded_share": exceedance_share(m["samples"], ls.site.line, r.location,
                                                                        line.duration)}
                                    if "samples" in m else {})})
    return rows


# --------------------------------------------------------------------------- output

_HEAD = ("rank", "site", "defect", "repair", "worst receiver", "exceed./day", "KB_FTr day", "KB_FTr night",
         "DIN 4150-2 not met → met")


def _span(values, fmt: str) -> str:
    """'1.3–2' ('…' for an open end)."""
    return "–".join("…" if x is None else format(x, fmt) for x in values)


def _defect_text(r) -> str:
    d = r["defect"]
    lo, hi = d["height_mm_low"], d["height_mm_high"]
    rng = "" if lo is None and hi is None else f" ({_span([lo, hi], 'g')})"
    return f"{d['type']} {d['height_mm']:g}{rng} mm"


def _cells(r) -> list[str]:
    met = {}
    for c in r["now_met"]:
        met.setdefault(c["receiver"], []).append(c["period"])
    return [str(r["rank"]), r["site"], _defect_text(r), f"{r['repair']['label']} → {r['repair']['defect_after']}",
            r["worst_receiver"],
            f"{r['exceedances_per_day_before']:.1f} → {r['exceedances_per_day_after']:.1f}"
            + ("" if r.get("benefit") in (None, "none") and not r["exceedances_removed_per_day"] else
               f" ({r['benefit']}: {_span(r['exceedances_removed_per_day_range'], '.1f')} removed)"
               if "benefit" in r else ""),
            f"{r['kb_ftr_day_before']:.3f} → {r['kb_ftr_day_after']:.3f}",
            f"{r['kb_ftr_night_before']:.3f} → {r['kb_ftr_night_after']:.3f}",
            "; ".join(f"{k} ({', '.join(v)})" for k, v in met.items()) or "-"]


def format_table(rows: list[dict]) -> str:
    """The ranked table as aligned text."""
    cells = [list(_HEAD)] + [_cells(r) for r in rows]
    w = [max(len(c[j]) for c in cells) for j in range(len(_HEAD))]
    lines = ["  ".join(c[j].ljust(w[j]) for j in range(len(c))).rstrip() for c in cells]
    lines.insert(1, "  ".join("-" * x for x in w))
    for r in rows:
        iv = r["interval"]
        if iv:
            hs = _span([iv["height_mm_low"], iv["height_mm_high"]], "g")
            lines.append(f"  {r['site']}: over the height's interval {hs} mm, before repair: exceedances/day "
                         f"{_span(iv['exceedances_per_day_before'], '.1f')}, KB_FTr day "
                         f"{_span(iv['kb_ftr_day_before'], '.3f')}, night {_span(iv['kb_ftr_night_before'], '.3f')}")
    return "\n".join(lines)


def format_markdown(rows: list[dict]) -> str:
    """The ranked table as Markdown (for the report)."""
    out = ["| " + " | ".join(_HEAD) + " |", "|" + "---|" * len(_HEAD)]
    out += ["| " + " | ".join(_cells(r)) + " |" for r in rows]
    return "\n".join(out) + "\n"


_CSV_KEYS = ("rank", "site", "defect_type", "height_mm", "height_mm_low", "height_mm_high", "defect_source",
             "repair", "residual_mm", "worst_receiver", "exceedances_per_day_before", "exceedances_per_day_after",
             "exceedances_removed_per_day", "kb_ftr_day_before", "kb_ftr_day_after", "kb_ftr_night_before",
             "kb_ftr_night_after", "kb_ftr_reduction_day", "kb_ftr_reduction_night", "din4150_2_day_before",
             "din4150_2_day_after", "din4150_2_night_before", "din4150_2_night_after", "now_met",
             "exceedances_removed_per_day_low", "exceedances_removed_per_day_high", "benefit")


def write_outputs(rows: list[dict], passages: list[dict], out_dir) -> list[pathlib.Path]:
    """repairs.csv (the ranked table), passages.csv (every class at every receiver), repairs.md."""
    import csv
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    def fmt(x):
        return f"{x:.6g}" if isinstance(x, float) else ("" if x is None else x)
    with open(out / "repairs.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(_CSV_KEYS)
        for r in rows:
            d = r["defect"]
            flat = {**r, "defect_type": d["type"], "height_mm": d["height_mm"], "height_mm_low": d["height_mm_low"],
                    "height_mm_high": d["height_mm_high"], "defect_source": d["source"],
                    "repair": r["repair"]["label"], "residual_mm": r["repair"]["residual_mm"],
                    "now_met": "; ".join(f"{c['receiver']} {c['period']}" for c in r["now_met"])}
            rr = r.get("exceedances_removed_per_day_range") or [None, None]
            flat.update(exceedances_removed_per_day_low=rr[0], exceedances_removed_per_day_high=rr[1],
                        benefit=r.get("benefit"))
            w.writerow([fmt(flat[k]) for k in _CSV_KEYS])
    keys = list(passages[0]) if passages else []
    with open(out / "passages.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for p in passages:
            w.writerow({k: fmt(v) for k, v in p.items()})
    (out / "repairs.md").write_text(format_markdown(rows))
    return [out / "repairs.csv", out / "passages.csv", out / "repairs.md"]


def _json_safe(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def report(line: Line, rows: list[dict], simulations: int, elapsed_s: float, warnings: list) -> dict:
    """The ``--json`` document: {"repairs": [...], "line", "settings", "traffic", ...}."""
    return _json_safe({
        "repairs": rows, "line": line.name, "file": line.path,
        "settings": {"area": line.area, "source": line.source, "din4150_3_duration": line.duration,
                     "limits": {p: dataclasses.asdict(din4150_2.limits(line.area, p, line.source)) for p in PERIODS}},
        "traffic": {p: [{"vehicle": c.vehicle, "speed_kmh": c.key[1], "passages": c.passages}
                        for c in line.traffic[p]] for p in PERIODS},
        "passages_per_day": line.passages_per_day(), "simulations": simulations,
        "elapsed_s": round(elapsed_s, 3), "warnings": warnings})
