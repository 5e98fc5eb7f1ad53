"""The numbers and figures of a campaign report, collected through the core.

Per bag: :func:`railvib.io.bags.bag_info` (files, span, completeness per sensor), ``railvib analyze``'s
bag analysis (:func:`railvib.analyze.run`, so every number equals ``railvib analyze BAG --json`` with the
same options) once per DIN 4150-2 period asked for, the recorded ``/railvib/passages`` (measured and
predicted, as the live comparator published them) and ``/railvib/alarms``, and one pass over the sensor
chunks for the instruments and the samples around each passage (its dominant frequency for the
DIN 4150-3 chart; the time histories of the worst passages). With a site, the worst passages' recorded
``/railvib/forces`` through the site's mobilities (``railvib analyze BAG --site``'s prediction) give
the predicted velocity beside the measured one. Figures come from :mod:`railvib.plots`.
"""
from __future__ import annotations

import base64
import copy
import datetime
import io
import math
import pathlib
import subprocess

import numpy as np

from railvib.io.tabular import RecordError, Record

#: seconds of signal kept before a passage's start and after its end in its time histories [s]
PRE_S, POST_S = 2.0, 1.0
#: how far the bag's arrival order may run ahead of a passage's end before it is closed [s]
ORDER_SLACK_S = 30.0


def is_bag(path: pathlib.Path) -> bool:
    """A rosbag2 directory: metadata.yaml, or MCAP / sqlite3 files in it."""
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap"))
                              or any(path.glob("*.mcap.zstd")) or any(path.glob("*.db3")))


#: how deep find_bags looks below the folder it is given (the recorder's bags_dir/<campaign>/<stamp>/,
#: and one more level for a folder of such folders)
MAX_BAG_DEPTH = 3


def find_bags(path) -> list[pathlib.Path]:
    """The bag ``path``, or every bag in the folder ``path`` down to MAX_BAG_DEPTH levels (the
    recorder's ``bags_dir/<campaign>/<stamp>/``; a bag's own folders are not searched), sorted by
    path, those at different depths alike. RecordError if there is none."""
    p = pathlib.Path(path)
    if not p.exists():
        raise RecordError(f"{p}: no such file or directory: expected a bag or a folder of bags")
    if not p.is_dir():
        raise RecordError(f"{p}: not a directory: expected a bag or a folder of bags")
    if is_bag(p):
        return [p]
    bags, level = [], [p]
    for _ in range(MAX_BAG_DEPTH):
        nxt = []
        for d in level:
            for sub in sorted(x for x in d.iterdir() if x.is_dir()):
                (bags if is_bag(sub) else nxt).append(sub)
        level = nxt
    if not bags:
        raise RecordError(f"{p}: no bag in this folder (expected metadata.yaml or .mcap/.db3 files in it or in "
                          f"its sub-folders, down to {MAX_BAG_DEPTH} levels)")
    return sorted(bags)


def software_version() -> str:
    """``railvib <version>`` and, in a git checkout, ``git describe``."""
    import railvib
    from railvib.cli import ROOT
    text = f"railvib {railvib.__version__}"
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty", "--tags"],
                             capture_output=True, text=True, timeout=5)
        if out.returncode == 0 and out.stdout.strip():
            text += f" (git {out.stdout.strip()})"
    except (OSError, subprocess.SubprocessError):
        pass
    return text


def utc(t_s) -> str:
    """An epoch time [s] as UTC text; record time (< 1e9 s) as seconds."""
    if t_s is None or not math.isfinite(t_s):
        return "-"
    if t_s > 1e9:
        return datetime.datetime.fromtimestamp(t_s, datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    return f"t = {t_s:.3f} s"


def _num(x, k=1.0):
    return None if x is None or not math.isfinite(float(x)) else float(x) * k


def _stamp(t) -> float:
    return t.sec + t.nanosec * 1e-9


SEVERITIES = {0: "INFO", 1: "WARNING", 2: "ALARM", 3: "CLEAR"}
SOURCES = {0: "measured", 1: "predicted"}


def recorded_messages(bag, info, dec) -> tuple[dict, list, list]:
    """({passage_id: the last PassageEvent published for it, as a dict}, [alarms as dicts],
    [problems]) from the bag's /railvib/passages and /railvib/alarms."""
    from railvib.io.bags import iter_raw
    from railvib.topics import ALARMS, PASSAGES
    passages, alarms, problems = {}, [], []
    topics = [t for t in (PASSAGES, ALARMS) if t in info.topics]
    for topic, type_name, _t, data in iter_raw(bag, topics, info):
        if not dec.can_decode(type_name):
            continue
        try:
            m = dec.decode(type_name, data)
        except Exception as exc:  # noqa: BLE001 - one bad message must not lose the report
            problems.append(f"{bag}: a message on {topic} does not decode ({exc})")
            continue
        if topic == PASSAGES:
            sensors = [{"sensor_id": s.sensor_id, "axis": s.axis, "measured_ppv_mm_s": _num(s.measured_ppv, 1e3),
                        "predicted_ppv_mm_s": _num(s.predicted_ppv, 1e3), "measured_kb_fmax": _num(s.measured_kb_fmax),
                        "predicted_kb_fmax": _num(s.predicted_kb_fmax), "ppv_error_db": _num(s.ppv_error_db),
                        # the live prediction's interval (older bags: None)
                        "predicted_ppv_mm_s_interval": _interval_of(s)}
                       for s in m.sensors]
            old = passages.get(m.passage_id)
            new = {"passage_id": m.passage_id, "t_start_s": _stamp(m.start), "t_end_s": _stamp(m.end),
                   "vehicle": m.vehicle, "speed_kmh": _num(m.speed, 3.6),
                   "speed_uncertainty_kmh": _num(m.speed_uncertainty, 3.6), "speed_method": m.speed_method,
                   "speed_note": m.speed_note, "defect": {"type": m.defect.type, "height_mm": _num(m.defect.height, 1e3)},
                   "sensors": sensors}
            if old is not None and not any(s["predicted_ppv_mm_s"] is not None for s in sensors):
                new["sensors"] = old["sensors"] if any(s["predicted_ppv_mm_s"] is not None for s in old["sensors"]) \
                    else sensors
            passages[m.passage_id] = new
        else:
            alarms.append({"t_s": _stamp(m.header.stamp), "severity": SEVERITIES.get(m.severity, str(m.severity)),
                           "source": SOURCES.get(m.source, str(m.source)), "standard": m.standard, "clause": m.clause,
                           "sensor_id": m.sensor_id, "axis": m.axis, "quantity": m.quantity, "value": _num(m.value),
                           "limit": _num(m.limit), "frequency_hz": _num(m.frequency), "passage_id": m.passage_id,
                           "text": m.text})
    alarms.sort(key=lambda a: a["t_s"])
    return passages, alarms, problems


class _Window:
    """The samples of every sensor around one passage [w0, w1] (NaN where none arrived)."""

    def __init__(self, pid, w0, w1):
        self.pid, self.w0, self.w1 = pid, w0, w1
        self.data = {}   # sensor → (fs, axes, array [n_axes, n])

    def add(self, sid, t0, fs, axes, x):
        if sid not in self.data:
            self.data[sid] = (fs, list(axes), np.full((len(axes), int(round((self.w1 - self.w0) * fs))), np.nan))
        fs0, axes0, buf = self.data[sid]
        if fs != fs0 or list(axes) != axes0:
            return
        i0 = int(round((t0 - self.w0) * fs))
        a, b = max(i0, 0), min(i0 + x.shape[1], buf.shape[1])
        if b > a:
            buf[:, a:b] = x[:, a - i0:b - i0]


def scan_chunks(bag, info, dec, windows: list, on_close) -> dict:
    """One pass over the sensor chunks: the instruments ({sensor_id: kind, quantity, unit, axes,
    sample rates, location (frame_id), chunks, first and last sample time}) and, for every window
    (pid, w0, w1), its samples, handed to ``on_close(window)`` once the bag has moved past it."""
    from railvib.io.bags import iter_raw
    from railvib.topics import SENSOR_PREFIX, SENSOR_TYPE
    kinds = {0: "geophone", 1: "accelerometer", 2: "force"}
    topics = [t for t, v in info.topics.items() if t.startswith(SENSOR_PREFIX) and v.type == SENSOR_TYPE]
    pending = sorted(windows, key=lambda w: w[1])
    open_, k, inst = [], 0, {}
    for _topic, type_name, _t, data in iter_raw(bag, topics, info):
        m = dec.decode(type_name, data)
        t0, fs, n = _stamp(m.header.stamp), float(m.sample_rate), int(m.samples_per_axis)
        s = inst.setdefault(m.sensor_id, {"sensor_id": m.sensor_id, "kind": kinds.get(int(m.kind), str(m.kind)),
                                          "quantity": m.quantity, "unit": m.unit, "axes": list(m.axes),
                                          "sample_rates_hz": [], "location": m.header.frame_id, "chunks": 0,
                                          "first_s": t0, "last_s": t0})
        s["chunks"] += 1
        s["last_s"] = max(s["last_s"], t0 + (n / fs if fs > 0 else 0))
        s["first_s"] = min(s["first_s"], t0)
        if fs not in s["sample_rates_hz"]:
            s["sample_rates_hz"].append(fs)
        if fs <= 0 or n == 0:
            continue
        t1 = t0 + n / fs
        while k < len(pending) and pending[k][1] <= t1:
            open_.append(_Window(*pending[k]))
            k += 1
        x = None
        for w in open_:
            if w.w0 < t1 and t0 < w.w1:
                if x is None:
                    x = np.asarray(m.samples, dtype=np.float64).reshape(len(m.axes), n)
                w.add(m.sensor_id, t0, fs, m.axes, x)
        for w in [w for w in open_ if w.w1 + ORDER_SLACK_S < t0]:
            open_.remove(w)
            on_close(w)
    for w in open_ + [_Window(*p) for p in pending[k:]]:
        on_close(w)
    return inst


def _location_of(channel: dict, line: int) -> tuple[str, str]:
    """(location, duration) of the DIN 4150-3 class the analysis judged a channel by."""
    from railvib.standards import din4150_3
    for loc in din4150_3.Location:
        for dur in din4150_3.Duration:
            if din4150_3.describe(line, loc, dur) == channel["din4150_3"]["class"]:
                return loc.value, dur.value
    return "foundation", "short_term"


def figure_uri(fig_writer, suffix=".png") -> str:
    """A figure written by ``fig_writer(path)`` as a data: URI."""
    import tempfile
    with tempfile.TemporaryDirectory(prefix="railvib-report-") as tmp:
        path = pathlib.Path(tmp) / f"fig{suffix}"
        fig_writer(path)
        mime = "image/svg+xml" if suffix == ".svg" else "image/png"
        return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode()


def din4150_3_figure(title, channels: dict, passage_points: dict, location, duration, predicted=None) -> str:
    """The DIN 4150-3 chart of one sensor (PNG data URI): the guideline lines, each channel's record
    maximum (large markers, railvib.plots.din4150_3_chart), every passage (small markers) and, in
    ``predicted`` ({channel: [(frequency [Hz], predicted PPV [mm/s], [low, high] or None)]}), the
    passages' predicted PPV with its interval as a vertical bar."""
    from railvib.plots import _plt, din4150_3_chart
    plt = _plt()

    def write(path):
        fig, ax = plt.subplots(figsize=(7.5, 5.0))
        din4150_3_chart(ax, [(f"{n}: record maximum", c["dominant_frequency_hz"], c["ppv_mm_s"])
                             for n, c in channels.items()], location, duration)
        for n, pts in passage_points.items():
            pts = [(f, p) for f, p in pts if f is not None and p is not None and math.isfinite(f) and p > 0]
            if pts:
                ax.plot([f for f, _ in pts], [p for _, p in pts], "x", ms=7, mew=1.4, label=f"{n}: passages ({len(pts)})")
        for n, pts in (predicted or {}).items():
            pts = [(f, p, iv) for f, p, iv in pts if f is not None and p is not None and math.isfinite(f) and p > 0]
            if not pts:
                continue
            f = np.array([x[0] for x in pts])
            c = np.array([x[1] for x in pts])
            with_iv = [(fi, ci, iv) for fi, ci, iv in pts if iv is not None and None not in iv]
            line, = ax.plot(f, c, "o", ms=4, mfc="none", label=f"{n}: predicted"
                            + (", with its interval" if with_iv else "") + f" ({len(pts)})")
            if with_iv:
                ax.errorbar([x[0] for x in with_iv], [x[1] for x in with_iv],
                            yerr=[[max(x[1] - x[2][0], 0.0) for x in with_iv], [max(x[2][1] - x[1], 0.0) for x in with_iv]],
                            fmt="none", ecolor=line.get_color(), elinewidth=1.0, capsize=3, alpha=0.8)
        ax.set_ylim(top=max(100.0, ax.get_ylim()[1]))
        ax.legend(fontsize=7)
        ax.set_title(f"{title} — {ax.get_title()}", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
    return figure_uri(write)


def _interval_of(s):
    """[low, high] [mm/s] of a SensorPassageResult's predicted PPV interval, or None (none recorded)."""
    lo, hi = (_num(getattr(s, k, math.nan), 1e3) for k in ("predicted_ppv_low", "predicted_ppv_high"))
    conf = getattr(s, "interval_confidence", math.nan)
    return [lo, hi] if lo is not None and hi is not None and math.isfinite(conf) and conf > 0 else None


def predicted_histories(bag, info, dec, site, pids, samples: int = 0, confidence: float = 0.9) -> dict:
    """{passage_id: (time [s] (epoch), velocity [m/s] [n_mobility_receivers, n], fs [Hz], mobility
    receiver names, {receiver: ReceiverInterval} or {})} of the passages ``pids`` that have recorded
    /railvib/forces: the first message of each through ``site``'s mobilities, exactly as ``railvib
    analyze BAG --site`` (railvib.analyze.bag_comparison → passage_compare.predicted_of_forces →
    predicted_velocity); with ``samples`` > 0 its interval (railvib.prediction.uncertainty
    .passage_intervals: the vehicle, track, speed and its uncertainty, and the defect the forces name)."""
    from railvib.analyze import iter_forces
    from railvib.monitoring.passage_compare import force_record_of_msg, predicted_velocity
    from railvib.topics import FORCES
    out = {}
    if site is None or FORCES not in info.topics:
        return out
    for _topic, type_name, _t, data in iter_forces(bag, info):
        m = dec.decode(type_name, data)
        if m.passage_id not in pids or m.passage_id in out:
            continue
        t, v, fs = predicted_velocity(force_record_of_msg(m), site.prediction_mobility)
        intervals = {}
        if samples:
            from railvib.physics import Defect
            from railvib.prediction.uncertainty import passage_intervals
            d = m.defect
            intervals = passage_intervals(m.vehicle, getattr(m, "track", "") or "ballasted",
                                          Defect(d.type, d.height, d.length, rails=d.rails or "both"), m.speed,
                                          getattr(m, "speed_uncertainty", math.nan), site.prediction_mobility,
                                          list(site.prediction_mobility.receivers), samples, confidence, fs,
                                          seed_text=m.passage_id)
        out[m.passage_id] = (t, v, fs, list(site.prediction_mobility.receivers), intervals)
    return out


def predicted_history_figure(name, t_meas, v_meas, fs_meas, t_pred, v_pred, fs_pred, interval=None) -> str:
    """Measured and predicted velocity [m/s] at one receiver, and their KB_F(t) (railvib.signal
    .meter.kb_f_series), over time from the passage's start [s] (PNG data URI); ``interval``
    (a ReceiverInterval): the bands where the predicted PPV (±) and KB_Fmax may lie."""
    from railvib.plots import _plt
    from railvib.signal.meter import kb_f_series
    plt = _plt()

    def write(path):
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.2))
        for t, v, fs, label, style in ((t_meas, v_meas, fs_meas, "measured", "-"),
                                       (t_pred, v_pred, fs_pred, "predicted", "-")):
            axes[0].plot(t, v * 1e3, style, lw=0.6, label=f"{name} {label}")
            axes[1].plot(t, kb_f_series(v[None, :], fs)[0], style, lw=0.8, label=f"{name} {label}")
        if interval is not None and all(x is not None and math.isfinite(x) for x in interval.ppv_m_s):
            lo, hi = (x * 1e3 for x in interval.ppv_m_s)
            pct = f"{interval.confidence * 100:.0f} %"
            axes[0].axhspan(lo, hi, color="C1", alpha=0.18, lw=0,
                            label=f"predicted PPV, {pct}: {lo:.3g}–{hi:.3g} mm/s (mostly {interval.largest_source})")
            axes[0].axhspan(-hi, -lo, color="C1", alpha=0.18, lw=0)
            klo, khi = interval.kb_fmax
            if klo is not None and khi is not None:
                axes[1].axhspan(klo, khi, color="C1", alpha=0.18, lw=0, label=f"predicted KB_Fmax, {pct}")
        axes[0].set(xlabel="time from the passage's start [s]", ylabel="velocity [mm/s]",
                    title=f"{name}: measured and predicted velocity")
        axes[1].set(xlabel="time from the passage's start [s]", ylabel="KB_F [-]", title=f"{name}: KB_F(t)")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
    return figure_uri(write)


def prediction_panels(site, worst, passages, measured, predicted) -> dict:
    """{passage_id: [{receiver, predicted_ppv_mm_s, predicted_kb_fmax, uri}]} for the worst passages
    with recorded forces, one per site receiver the passage measured (the receivers ``analyze
    --site`` compares); the predicted metrics are those of the drawn history (passage_compare.metrics_of)."""
    from railvib.monitoring.passage_compare import metrics_of
    out = {}
    by_id = {p["passage_id"]: p for p in passages}
    names = [r.name for r in site.receivers]
    for pid in worst:
        if pid not in predicted:
            continue
        t, v, fs, mob_names, intervals = predicted[pid]
        p = by_id[pid]
        chans = [f"{s}/{a}" for s, a, _ppv, _kb in p["sensors"]]
        panels = []
        for n in [c for c in chans if c in names]:
            row = v[mob_names.index(n)]
            met = metrics_of(row[None, :], fs, [n])[n]
            fs_m, v_m = measured.get((pid, n), (None, None))
            if v_m is None:
                continue
            t_m = -PRE_S + np.arange(v_m.size) / fs_m
            iv = intervals.get(n)
            panels.append({"receiver": n, "predicted_ppv_mm_s": _num(met["ppv"], 1e3),
                           "predicted_kb_fmax": _num(met["kb_fmax"]),
                           "predicted_ppv_mm_s_interval": None if iv is None else [_num(x, 1e3) for x in iv.ppv_m_s],
                           "predicted_kb_fmax_interval": None if iv is None else list(iv.kb_fmax),
                           "interval_largest_source": None if iv is None else iv.largest_source,
                           "uri": predicted_history_figure(n, t_m, v_m, fs_m, t - p["t_start_s"], row, fs, iv)})
        out[pid] = panels
    return out


def _analyze_args(base, bag, period):
    ns = copy.copy(base)
    ns.input, ns.period = pathlib.Path(bag), period
    return ns


def collect(path, analyze_args, periods=("day", "night"), worst_n: int = 3, progress="stderr", site=None,
            interval_samples: int = 0, confidence: float = 0.9) -> dict:
    """Everything the report shows for a bag or a folder of bags. ``analyze_args``: the namespace of
    ``railvib analyze``'s parser (its evaluation options); ``periods``: the DIN 4150-2 periods judged
    (the first is the main analysis); ``worst_n``: passages shown with their time histories; ``site``
    (railvib.prediction.site.Site or None): their predicted histories from the recorded forces, with
    their interval when ``interval_samples`` > 0; the DIN 4150-3 chart shows the predicted PPV of every
    passage with its interval where the live comparator recorded one."""
    from railvib import analyze
    from railvib.io.bags import Decoder, bag_info
    from railvib.progress import progress_line
    bags = find_bags(path)
    total = len(bags) * (2 + len(periods))
    done = 0

    def step():
        nonlocal done
        done += 1
        progress_line(done, total, progress, label="report", what="steps")
    progress_line(0, total, progress, label="report", what="steps")
    out = {"input": str(path), "software": software_version(), "generated": utc(datetime.datetime.now().timestamp()),
           "settings": None, "periods": list(periods), "worst_n": worst_n, "bags": [], "warnings": [],
           "site": None if site is None else {"name": site.name, "path": site.path}}
    for bag in bags:
        info = bag_info(bag)
        step()
        runs = {}
        for period in periods:
            runs[period] = analyze.run(_analyze_args(analyze_args, bag, period))
            step()
        main = runs[periods[0]]
        out["settings"] = out["settings"] or main["settings"]
        dec = Decoder(info)
        recorded, alarms, problems = recorded_messages(bag, info, dec)
        passages = main["passages"]
        line = main["settings"]["line"]
        ev = {n: _location_of(c, line) for n, c in main["channels"].items()}
        # the worst passages: the largest measured PPV of any axis
        def peak(p):
            return max([r[2] for r in p["sensors"] if r[2] is not None] or [0.0])
        worst = [p["passage_id"] for p in sorted(passages, key=peak, reverse=True)[:worst_n]]
        windows = [(p["passage_id"], p["t_start_s"] - PRE_S, p["t_end_s"] + POST_S) for p in passages]
        freq, histories, measured = {}, {}, {}
        site_names = set() if site is None else {r.name for r in site.receivers}

        def on_close(w: _Window):
            from railvib.evaluation import EvaluationSettings, evaluate
            from railvib.signal.meter import analyze_record
            for sid, (fs, axes, buf) in w.data.items():
                names = [f"{sid}/{a}" for a in axes]
                missing = int(np.isnan(buf).any(axis=0).sum())
                v = np.nan_to_num(buf)
                if v.shape[1] / fs < 1.0:
                    continue
                res = analyze_record(v, fs, names, w.w0, allow_low_rate=True)
                for n in names:
                    freq[(w.pid, n)] = _num(res[n].dominant_frequency_hz)
                if w.pid in worst:
                    for i, n in enumerate(names):
                        if n in site_names:
                            measured[(w.pid, n)] = (fs, v[i].copy())
                    s = main["settings"]
                    loc, dur = ev.get(names[0], ("foundation", "short_term"))
                    es = EvaluationSettings(**{**s, "location": loc, "duration": dur, "cycles": "passage"})
                    rep = {"channels": {n: evaluate(res[n], es) for n in names}}
                    # time from the passage's start [s]
                    rec = Record(names, v, fs, -PRE_S, f"passage {w.pid}, sensor {sid} (time from its start)")
                    from railvib.plots import analyze_figure
                    histories.setdefault(w.pid, []).append(
                        {"sensor_id": sid, "missing_samples": missing,
                         "uri": figure_uri(lambda p: analyze_figure(p, rec, rep, es))})
        instruments = scan_chunks(bag, info, dec, windows, on_close)
        predicted = prediction_panels(site, worst, passages, measured,
                                      predicted_histories(bag, info, dec, site, set(worst), interval_samples,
                                                          confidence)) if site else {}
        step()
        for p in passages:
            p["frequency_hz"] = {f"{r[0]}/{r[1]}": freq.get((p["passage_id"], f"{r[0]}/{r[1]}")) for r in p["sensors"]}
            p["recorded"] = recorded.get(p["passage_id"])
        only_recorded = [r for pid, r in recorded.items() if pid not in {p["passage_id"] for p in passages}]
        charts = {}
        for sid in instruments:
            chans = {n: c for n, c in main["channels"].items() if n.split("/")[0] == sid}
            if not chans:
                continue
            pts = {n: [(p["frequency_hz"].get(n), r[2] * 1e3 if r[2] is not None else None)
                       for p in passages for r in p["sensors"] if f"{r[0]}/{r[1]}" == n] for n in chans}
            # the live prediction of each passage with its interval, at the measured dominant frequency
            pred = {n: [(p["frequency_hz"].get(n), s["predicted_ppv_mm_s"], s["predicted_ppv_mm_s_interval"])
                        for p in passages if p["recorded"] for s in p["recorded"]["sensors"]
                        if f"{s['sensor_id']}/{s['axis']}" == n and s["predicted_ppv_mm_s"] is not None]
                    for n in chans}
            loc, dur = ev[next(iter(chans))]
            charts[sid] = din4150_3_figure(sid, chans, pts, loc, dur, pred)
        out["bags"].append({"path": str(bag), "info": info, "analysis": runs, "instruments": instruments,
                            "passages": passages, "only_recorded": only_recorded, "recorded_alarms": alarms,
                            "has_alarm_topic": any(t.endswith("/alarms") for t in info.topics),
                            "worst": worst, "histories": histories, "predicted": predicted, "charts": charts,
                            "locations": ev, "problems": list(info.problems) + problems})
        out["warnings"] += main["warnings"] + problems
    return out
