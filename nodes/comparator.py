"""comparator node: every /railvib/sensors/<id> → /railvib/metrics, /railvib/alarms,
/railvib/passages and /diagnostics.

Parameters (DIN 4150 classes as in ``railvib analyze``):
  line (int, 2), location ("foundation"), duration ("short_term")        DIN 4150-3 (per axis)
  sensors_files ([]): each sensor's location and vertical_axis
  area ("residential"), period ("day" | "night" | "clock"), source       DIN 4150-2
  time_zone ("UTC"), holidays ([])                                       day/night periods → /railvib/assessment
  warning_fraction (0.8), clear_fraction (0.7), hold_s (2.0)             alarm episodes
  alarm_levels (""), alarm_min_duration_s (0), alarm_overrides ([])      DIN 4150-3 alarm levels per sensor
  metrics_period_s (1.0), interval_s (60)                                /railvib/metrics, /railvib/intervals
  din45672_2 (true), working_range ("railway")                           DIN 45672-2 per passage
  indicative_kb (true), indicative_kb_alarms (false), preview (true)      < 200 Hz; /railvib/preview/<id>
  snapshot_pre_s, snapshot_post_s (0: off), snapshot_on, snapshots_dir   event snapshot bags
  onset_kb (0.1), onset_ppv_mm_s (0.3), passage_hold_s (2.0)             passage detection
  sensors (string[], empty = every sensor topic that appears)
  silence_timeout_s (2.0), campaign ("railvib")
  vehicles (string[], empty = every vehicle in config/vehicles)          speed and vehicle of a passage
  estimate_speed (true), nominal_speed_kmh (0.0 = none)                  ... from its axle-impact train
  site_file (""), prediction_rate_hz (2048)                              measured vs predicted per passage
  interval_samples (96; 0: none), interval_confidence (0.9)              ... with the prediction's interval
  defect_watch_passages (0 = off), defect_action_height_mm (0 = none),   the site's defect height every N
  defect_state_path ("")                                                 passages, a warning if it grows

With a site file (config/sites/*.yaml: receivers, their DIN 4150-3 location, the mobilities) it
subscribes to /railvib/forces: the forces the simulator predicted for a passage (at the speed and
vehicle estimated here) go through the site's mobilities (railvib.prediction.predict, the one
pipeline) and the passage is published again with measured and predicted PPV, KB_Fmax and VdB and
their errors in dB (railvib.monitoring.passage_compare); the running statistics of the PPV error
per axis are on /railvib/metrics; a predicted DIN 4150-3 exceedance is a VibrationAlarm with source
PREDICTED.

The work is in railvib.monitoring.comparator; this node converts messages and owns QoS,
discovery of sensor topics and diagnostics. The speed estimate of a closed passage
(railvib.monitoring.axle_speed, some 0.1-2 s of CPU) runs in a worker thread, so the chunks keep
flowing; the PassageEvent is published when it is done, in passage order.
"""
from __future__ import annotations

import collections
import concurrent.futures as cf
import math
import multiprocessing
import pathlib
import queue
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from railvib_msgs.msg import (AssessmentPeriod, AxisMetrics, PassageEvent, SensorPassageResult, VibrationAlarm,
                              VibrationChunk, VibrationMetrics, VibrationPreview, WheelRailForce)

from railvib import topics
from railvib.node_specs import NODE_PARAMETERS
from railvib.evaluation import EvaluationSettings
from railvib.monitoring import axle_speed
from railvib.monitoring.comparator import ChunkIn, Comparator
from railvib.monitoring.comparator_params import settings_from_params
from railvib.monitoring.passage_compare import (ErrorStats, compare, force_record_of_msg, measured_of_passage,
                                                predicted_of_forces)
from nodes import qos
from nodes.ros_util import (ERROR, NO_INTERVAL, OK, WARN, alarm_msg, declare, diagnostic_array, from_stamp, spin_node,
                             status, to_stamp)
from railvib.physics import Defect
from railvib.prediction.predicted_alarm import predicted_alarm
from railvib.prediction.uncertainty import IntervalCoverage, passage_intervals

PARAMETERS = NODE_PARAMETERS["comparator"]


class ComparatorNode(Node):
    def __init__(self):
        super().__init__("comparator")
        self.name_for_errors = f"comparator {self.get_name()}"
        p = self._params()
        nominal = p["nominal_speed_kmh"] / 3.6 if p["nominal_speed_kmh"] > 0 else math.nan
        self.settings = settings_from_params(p)     # ParamError naming the parameter
        self.settings.estimate_in_process = False
        self.silence_timeout_s = p["silence_timeout_s"]
        self.preview = p["preview"]
        self.pub_preview = {}
        self.core = Comparator(self.settings, p["sensors"] or None)
        self.nominal_m_s = nominal
        self.estimates = queue.Queue()
        self.estimate_s = []
        self.pending = 0
        self.pending_lock = threading.Lock()
        self.worker = threading.Thread(target=self._estimate_worker, daemon=True)
        self.worker.start()
        self.pub_alarm = self.create_publisher(VibrationAlarm, topics.ALARMS, qos.ALARMS)
        self.pub_metrics = self.create_publisher(VibrationMetrics, topics.METRICS, qos.METRICS)
        self.pub_passage = self.create_publisher(PassageEvent, topics.PASSAGES, qos.PASSAGES)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        # created with their first message (transient local: a late subscriber still gets it), so a
        # bag has no empty topics
        self.pub_period = self.pub_interval = None
        self.snap = None
        if p["snapshot_pre_s"] > 0 or p["snapshot_post_s"] > 0:
            from railvib.monitoring.snapshots import Snapshotter
            self.snap = Snapshotter(p["snapshot_pre_s"], p["snapshot_post_s"])
            self.snap_on = {x.strip() for x in p["snapshot_on"].split(",")}
            self.snap_dir = pathlib.Path(p["snapshots_dir"] or pathlib.Path(__file__).resolve().parents[1] / "bags"
                                         / p["campaign"] / "snapshots")
            self.snapshots = {"written": 0, "incomplete": 0, "failed": 0, "last": "", "last_error": ""}
            self.snap_jobs = queue.Queue()
            threading.Thread(target=self._snapshot_worker, daemon=True).start()
        self.subs = {}
        self.last_rx = {}
        self.lag_s = {}
        self.proc_s = []
        self.received = 0
        self.site, self.prediction_rate_hz = None, p["prediction_rate_hz"]
        self.closed = {}            # passage_id → PassageOut, the last 50 published
        self.compared = {}          # passage_id → comparisons (published again with the prediction)
        self.stats_db = ErrorStats()
        self.prediction_jobs = queue.Queue()
        self.predictions = {"compared": 0, "failed": 0, "unknown_passage": 0, "last_error": "", "intervals": 0}
        self.interval_samples, self.interval_confidence = p["interval_samples"], p["interval_confidence"]
        if self.interval_samples and not (10 <= self.interval_samples <= 5000 and 0 < self.interval_confidence < 1):
            raise ValueError(f"interval_samples must be 0 or 10..5000 and interval_confidence in (0, 1), got "
                             f"{self.interval_samples} and {self.interval_confidence}")
        self.interval_pool = None   # one process of its own for the interval's passages (spawned: no fork of DDS)
        self.coverage = IntervalCoverage()
        if p["site_file"]:
            from railvib.prediction.site import load_site
            self.site = load_site(p["site_file"])
            self.create_subscription(WheelRailForce, topics.FORCES, self.on_forces, qos.FORCES)
            self.watch = None
            if p["defect_watch_passages"] > 0:
                from railvib.prediction.defect_watch import DefectWatch
                from railvib.prediction.observations import fit_receivers
                mob = self.site.prediction_mobility
                self.watch_receivers = fit_receivers([mob.left, mob.right] if hasattr(mob, "left") else [mob])
                self.watch = DefectWatch(mob, self.site.defect["type"], p["defect_watch_passages"],
                                         action_height_m=p["defect_action_height_mm"] * 1e-3 or None,
                                         state_path=p["defect_state_path"] or None)
            threading.Thread(target=self._prediction_worker, daemon=True).start()
        self._later = collections.deque()      # (function, args) to run after the waiting chunks
        self._later_gc = self.create_guard_condition(self._run_later)
        self.later_s = []
        self.create_timer(1.0, lambda: self._defer(self.discover))
        self.create_timer(0.5, lambda: self._defer(self.publish_diagnostics))
        for sid in p["sensors"]:
            self._subscribe(topics.sensor_topic(sid))
        self.discover()
        self._t0 = time.monotonic()

    def _params(self):
        lists = [name for name, (typ, _d, _doc) in PARAMETERS.items() if typ is list]
        for name in lists:
            from rcl_interfaces.msg import ParameterDescriptor, ParameterType
            self.declare_parameter(name, [""], ParameterDescriptor(type=ParameterType.PARAMETER_STRING_ARRAY))
        vals = declare(self, {k: v for k, v in PARAMETERS.items() if v[0] is not list})
        for name in lists:
            vals[name] = [s for s in self.get_parameter(name).value if s]
        return vals

    def discover(self):
        for name, types in self.get_topic_names_and_types():
            if name.startswith(topics.SENSOR_PREFIX) and name not in self.subs:
                if "railvib_msgs/msg/VibrationChunk" in types:
                    self._subscribe(name)

    def _subscribe(self, topic):
        if topic in self.subs:
            return
        self.subs[topic] = self.create_subscription(VibrationChunk, topic, self.on_chunk, qos.SENSOR_LIVE)
        sid = topic[len(topics.SENSOR_PREFIX):]
        if self.preview and sid not in self.pub_preview:   # offered before the first chunk, for subscribers
            self.pub_preview[sid] = self.create_publisher(VibrationPreview, topics.preview_topic(sid), qos.PREVIEW)
        self.get_logger().info(f"subscribed to {topic}")

    def on_chunk(self, m: VibrationChunk):
        t = time.perf_counter()
        self.received += 1
        self.last_rx[m.sensor_id] = time.monotonic()
        n = m.samples_per_axis
        samples = np.asarray(m.samples, dtype=np.float64)
        if samples.size != n * len(m.axes):
            self.get_logger().warn(f"chunk {m.sensor_id}#{m.sequence}: {samples.size} samples for "
                                   f"{len(m.axes)} axes x {n}: dropped")
            return
        t0 = from_stamp(m.header.stamp)
        if m.sample_rate > 0:  # how far behind the sample clock the node runs (epoch-stamped live data)
            self.lag_s[m.sensor_id] = time.time() - (t0 + n / m.sample_rate)
        chunk = ChunkIn(m.sensor_id, t0, m.sample_rate, list(m.axes),
                        samples.reshape(len(m.axes), n), m.sequence, m.flags, m.gap_samples, m.header.frame_id,
                        m.run_id)
        alarms, metrics, passages = self.core.process(chunk)
        for a in alarms:  # first: nothing else this chunk brings delays an alarm
            self.pub_alarm.publish(self.alarm_msg(a))
        # everything else once the sensor chunks that are waiting have been judged (_run_later)
        self._later.append((self._after_chunk, (m, t0, n, alarms, metrics, passages, self.core.take_previews(),
                                                self.core.take_onsets(), self.core.take_periods(),
                                                self.core.take_intervals())))
        self._later_gc.trigger()
        self.proc_s.append(time.perf_counter() - t)

    def _run_later(self):
        """The deferred work (guard condition): the executor runs it after the subscriptions that were
        ready with it, so a chunk waiting behind another is judged (and its alarms published) before
        the first chunk's previews, metrics, records and log lines go out."""
        t = time.perf_counter()
        while self._later:
            fn, args = self._later.popleft()
            fn(*args)
        self.later_s.append(time.perf_counter() - t)

    def _defer(self, fn, *args):
        self._later.append((fn, args))
        self._later_gc.trigger()

    def _after_chunk(self, m, t0, n, alarms, metrics, passages, previews, onsets, periods, intervals):
        """What a chunk brought besides its alarms: previews, DIN 4150-2 periods, interval records,
        snapshots, log lines, metrics, passages (to the speed estimate)."""
        if self.preview:
            for pv in previews:
                self._publish_preview(pv, m.header.frame_id)
        for po in periods:
            self._publish_period(po)
            self.get_logger().info(f"DIN 4150-2 {po.verdict.period} {po.verdict.date} {po.sensor_id}: "
                                   f"{po.verdict.overall} (coverage {po.verdict.coverage:.0%})")
        for mo in intervals:
            if self.pub_interval is None:
                self.pub_interval = self.create_publisher(VibrationMetrics, topics.INTERVALS, qos.INTERVALS)
            self.pub_interval.publish(self.metrics_msg(mo))
        if self.snap is not None:
            self._snapshot_chunk(m, t0, n, alarms, onsets)
        for a in alarms:
            if a.severity in (VibrationAlarm.SEVERITY_WARNING, VibrationAlarm.SEVERITY_ALARM):
                self.get_logger().warn(a.text)
            else:
                self.get_logger().info(a.text)
        for mo in metrics:
            self.pub_metrics.publish(self.metrics_msg(mo))
        for po in passages:
            with self.pending_lock:
                self.pending += 1
            self.estimates.put(po)

    def _publish_period(self, po):
        if self.pub_period is None:
            self.pub_period = self.create_publisher(AssessmentPeriod, topics.ASSESSMENT, qos.ASSESSMENT)
        self.pub_period.publish(self.period_msg(po))

    def _publish_preview(self, pv, frame_id):
        """VibrationPreview of one chunk on /railvib/preview/<id> (volatile, depth 10)."""
        sid, t_end, interval, peak, last, kb = pv
        pub = self.pub_preview.get(sid)
        if pub is None:
            pub = self.pub_preview[sid] = self.create_publisher(VibrationPreview, topics.preview_topic(sid), qos.PREVIEW)
        msg = VibrationPreview()
        msg.header.stamp = to_stamp(t_end)
        msg.header.frame_id = frame_id
        msg.sensor_id, msg.axes, msg.interval_s = sid, list(self.core.sensors[sid].axes), float(interval)
        msg.peak_m_s = [float(x) for x in peak]
        msg.v_m_s = [float(x) for x in last]
        msg.kb_f = [float(x) for x in kb]
        pub.publish(msg)

    def _snapshot_chunk(self, m, t0, n, alarms, onsets):
        """Event snapshots: triggers (ALARM, passage onset) and the chunk into the pre-trigger buffer."""
        if "alarm" in self.snap_on:
            for a in alarms:
                if a.severity == VibrationAlarm.SEVERITY_ALARM:
                    self.snap.trigger(a.t_s, f"alarm {a.standard} {a.sensor_id}/{a.axis} level {a.level * 100:g} %")
        if "passage" in self.snap_on:
            for pid, t in onsets:
                self.snap.trigger(t, f"passage {pid}")
        if m.sample_rate > 0:
            for s in self.snap.add(topics.sensor_topic(m.sensor_id), t0, m.sample_rate, n, m):
                self.snap_jobs.put(s)

    def _snapshot_worker(self):
        """Write each completed snapshot as a bag of its own (trimmed chunks, original CDR layout)."""
        from railvib.io.bag_writer import qos_to_dict
        from railvib.monitoring.snapshots import snapshot_dir, write_snapshot
        while True:
            s = self.snap_jobs.get()
            if s is None:
                return
            try:
                items = snapshot_items(s)
                self.snap_dir.mkdir(parents=True, exist_ok=True)
                d = snapshot_dir(self.snap_dir, self.settings.campaign, s)
                k = 1
                while d.exists():
                    d = d.with_name(f"{d.name.split('~')[0]}~{k}")
                    k += 1
                write_snapshot(d, items, {t: topics.SENSOR_TYPE for t, _d, _n in items},
                               {t: [qos_to_dict(qos.SENSOR)] for t, _d, _n in items},
                               {"campaign": self.settings.campaign, "snapshot_start_s": f"{s.start_s:.6f}",
                                "snapshot_end_s": f"{s.end_s:.6f}", "reasons": "; ".join(s.reasons),
                                "complete": str(s.complete).lower()})
                self.snapshots["written"] += 1
                self.snapshots["incomplete"] += not s.complete
                self.snapshots["last"] = str(d)
                self.get_logger().info(f"snapshot {d} ({s.end_s - s.start_s:.1f} s: {'; '.join(s.reasons)})")
            except Exception as exc:  # noqa: BLE001 - a failed snapshot must not stop the node
                self.snapshots["failed"] += 1
                self.snapshots["last_error"] = f"snapshot: {exc}"
                try:
                    self.get_logger().error(self.snapshots["last_error"])
                except Exception:  # noqa: BLE001
                    pass

    def _estimate_worker(self):
        """Speed and vehicle of each closed passage, then its PassageEvent (in passage order)."""
        while True:
            po = self.estimates.get()
            if po is None:
                return
            t = time.perf_counter()
            try:
                self.core.estimate(po)
            except Exception as exc:  # noqa: BLE001 - a failed estimate must not lose the passage
                po.speed_method, po.speed_note = axle_speed.NOMINAL, f"speed estimate failed: {exc}"
                po.speed_m_s = self.nominal_m_s
            self.estimate_s.append(time.perf_counter() - t)
            try:
                self.closed[po.passage_id] = po
                while len(self.closed) > 50:
                    self.closed.pop(next(iter(self.closed)))
                self.pub_passage.publish(self.passage_msg(po))
                self.get_logger().info(f"passage {po.passage_id}: {po.vehicle or '-'} "
                                       + (f"{po.speed_m_s * 3.6:.1f} ± {po.speed_uncertainty_m_s * 3.6:.1f} km/h"
                                          if po.speed_method == axle_speed.AXLE_SPACING else "")
                                       + f" ({po.speed_method}{': ' + po.speed_note if po.speed_note else ''})")
            except Exception as exc:  # noqa: BLE001 - report, keep the worker alive
                try:
                    self.get_logger().error(f"passage {po.passage_id}: not published: {exc!r}")
                except Exception:  # noqa: BLE001 - the node is shutting down
                    pass
            with self.pending_lock:
                self.pending -= 1

    def on_forces(self, m: WheelRailForce):
        self.prediction_jobs.put(m)

    def _prediction_worker(self):
        """Forces of a passage → predicted metrics at the site's receivers → the comparison."""
        while True:
            m = self.prediction_jobs.get()
            if m is None:
                return
            po = self.closed.get(m.passage_id)
            if po is None or m.passage_id in self.compared:
                self.predictions["unknown_passage"] += po is None
                continue
            try:
                rec = force_record_of_msg(m)
                names = [r.name for r in self.site.receivers]
                predicted = predicted_of_forces(rec, self.site.prediction_mobility, names, self.prediction_rate_hz)
                comps = compare(measured_of_passage(po), predicted)
                self.stats_db.add(comps)
                self.compared[m.passage_id] = comps
                while len(self.compared) > 50:
                    self.compared.pop(next(iter(self.compared)))
                self.predictions["compared"] += 1
                if not self.interval_samples:
                    for c in comps:
                        self._predicted_alarm(po, m, c)
                self.pub_passage.publish(self.passage_msg(po, comps, m))
                if self.interval_samples:   # the passage again, with its interval, and the alarms by it
                    intervals = self._interval(m, comps)
                    self.coverage.add(intervals)
                    self.predictions["intervals"] += 1
                    for c in comps:
                        self._predicted_alarm(po, m, c, intervals.get(c.receiver))
                    self.pub_passage.publish(self.passage_msg(po, comps, m, intervals))
                if self.watch is not None and po.speed_method == axle_speed.AXLE_SPACING:
                    self._watch(po)
                self.get_logger().info(f"passage {po.passage_id}: predicted vs measured PPV " + ", ".join(
                    f"{c.receiver} {c.error_db['ppv']:+.1f} dB" for c in comps))
            except Exception as exc:  # noqa: BLE001 - a bad force message must not stop the node
                self.predictions["failed"] += 1
                self.predictions["last_error"] = f"passage {m.passage_id}: {exc}"
                try:
                    self.get_logger().error(self.predictions["last_error"])
                except Exception:  # noqa: BLE001
                    pass

    def _watch(self, po):
        """The passage into the defect watch; an estimate is logged, a new growth warning alarmed."""
        from railvib.prediction.inversion import Observation
        ppv = {k: v["ppv"] for k, v in measured_of_passage(po).items() if k in self.watch_receivers}
        res = self.watch.add(Observation(po.speed_m_s, po.vehicle, ppv, po.t_start_s))
        if res.estimate is not None:
            e = res.estimate
            self.get_logger().info(f"defect {self.site.defect['type']} at {self.site.name}: {e.height_m * 1e3:.2f} mm "
                                   f"({e.low_m * 1e3:.2f}-{e.high_m * 1e3:.2f}) from {e.passages} passages")
        if res.new_warning:
            a = VibrationAlarm()
            a.header.stamp = to_stamp(po.t_start_s)
            a.header.frame_id = self.site.name
            a.severity, a.source = VibrationAlarm.SEVERITY_WARNING, VibrationAlarm.SOURCE_PREDICTED
            a.standard, a.clause = "maintenance", "defect growth"
            a.sensor_id, a.quantity = self.site.name, "defect_height"
            a.value = float(res.trend.latest_height_m)
            a.limit = float(self.watch.action_height_m) if self.watch.action_height_m else math.nan
            a.frequency, a.passage_id = math.nan, po.passage_id
            a.text = f"MAINTENANCE WARNING {self.site.name}: {self.site.defect['type']} {res.warning}"
            self.pub_alarm.publish(a)

    def _interval(self, m, comps) -> dict:
        """{receiver: ReceiverInterval} of a passage's prediction (railvib.prediction.uncertainty)."""
        if self.interval_pool is None:
            self.interval_pool = cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        d = m.defect
        return passage_intervals(m.vehicle, m.track, Defect(d.type, d.height, d.length, rails=d.rails or "both"),
                                 m.speed, m.speed_uncertainty, self.site.prediction_mobility,
                                 [c.receiver for c in comps], self.interval_samples, self.interval_confidence,
                                 self.prediction_rate_hz, executor=self.interval_pool,
                                 measured_ppv_m_s={c.receiver: c.measured.get("ppv", math.nan) for c in comps},
                                 seed_text=m.passage_id)

    def _predicted_alarm(self, po, m, c, interval=None):
        """A predicted DIN 4150-3 exceedance at a site receiver (railvib.prediction.predicted_alarm):
        a VibrationAlarm, source PREDICTED; with the interval, ALARM or WARNING by where it is exceeded."""
        r = next(x for x in self.site.receivers if x.name == c.receiver)
        ev = EvaluationSettings(line=self.site.line, location=r.location)
        al = predicted_alarm(c.receiver, c.predicted["ppv"], c.predicted.get("dominant_frequency_hz", math.nan), ev,
                             f"{m.vehicle} at {m.speed * 3.6:.0f} km/h over {m.defect.type} {m.defect.height * 1e3:g} mm",
                             interval.ppv_m_s if interval is not None else None, self.interval_confidence)
        if al is not None:
            self.pub_alarm.publish(alarm_msg(al, r.sensor_id, r.axis, po.passage_id, po.t_start_s))

    def close(self):
        """Publish the passages still being estimated (up to 10 s) and the running DIN 4150-2 periods
        (complete false), write the open snapshots, then stop the workers."""
        try:
            self._run_later()           # what the last chunks brought besides their alarms
            for po in self.core.running_periods():
                self._publish_period(po)
        except Exception:  # noqa: BLE001 - shutting down
            pass
        t_end = time.monotonic() + 10.0
        while self.pending > 0 and time.monotonic() < t_end:
            time.sleep(0.05)
        self.estimates.put(None)
        if self.interval_pool is not None:
            self.interval_pool.shutdown(wait=False, cancel_futures=True)
        if self.snap is not None:       # what the open snapshots have so far, marked incomplete
            for s in self.snap.flush():
                self.snap_jobs.put(s)
            self.snap_jobs.put(None)
            t_end = time.monotonic() + 10.0
            while not self.snap_jobs.empty() and time.monotonic() < t_end:
                time.sleep(0.05)

    def alarm_msg(self, a) -> VibrationAlarm:
        m = VibrationAlarm()
        m.header.stamp = to_stamp(a.t_s)
        m.header.frame_id = a.sensor_id
        m.severity, m.source, m.episode_id = a.severity, VibrationAlarm.SOURCE_MEASURED, a.episode_id
        m.standard, m.clause, m.sensor_id, m.axis, m.quantity = a.standard, a.clause, a.sensor_id, a.axis, a.quantity
        m.value, m.limit, m.frequency = float(a.value), float(a.limit), float(a.frequency_hz)
        m.passage_id, m.text, m.level = a.passage_id, a.text, float(a.level)
        return m

    def period_msg(self, po) -> AssessmentPeriod:
        """The DIN 4150-2 verdict of one period of one sensor."""
        v = po.verdict
        m = AssessmentPeriod()
        m.header.stamp = to_stamp(v.end_s)
        m.header.frame_id = po.sensor_id
        m.sensor_id, m.period, m.date = po.sensor_id, v.period, v.date
        m.start, m.end = to_stamp(v.start_s), to_stamp(v.end_s)
        m.complete, m.coverage, m.din4150_2_class = bool(v.complete), float(v.coverage), po.din4150_2_class
        m.a_u, m.a_o, m.a_r = (float(v.limits[k]) for k in ("a_u", "a_o", "a_r"))
        m.overall, m.kb_note = v.overall, po.kb_note
        axes = list(v.kb_fmax)
        m.axes = axes
        m.kb_fmax = [float(v.kb_fmax[a]) for a in axes]
        m.kb_ftm = [float(v.kb_ftm.get(a, math.nan)) for a in axes]
        m.kb_ftr = [float(v.kb_ftr[a]) for a in axes]
        m.verdict = [v.verdict[a] for a in axes]
        m.reason = [v.reason[a] for a in axes]
        m.investigate = [bool(v.investigate[a]) for a in axes]
        return m

    def metrics_msg(self, mo) -> VibrationMetrics:
        m = VibrationMetrics()
        m.header.stamp = to_stamp(mo.t_end_s)
        m.header.frame_id = mo.sensor_id
        m.sensor_id = mo.sensor_id
        m.interval_start = to_stamp(mo.t_start_s)
        m.din4150_3_class = mo.din4150_3_class
        m.din4150_2_class = mo.din4150_2_class
        m.period, m.kb_note = mo.period, mo.kb_note
        m.period_coverage = float(mo.running.coverage) if mo.running is not None else 0.0
        m.axes = [AxisMetrics(**{k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in ax.items()})
                  for ax in mo.axes]
        for ax in m.axes:
            st = self.stats_db.get(f"{mo.sensor_id}/{ax.axis}", "ppv")
            ax.compared_passages = int(st["n"])
            ax.ppv_error_db_mean, ax.ppv_error_db_std = float(st["mean_db"]), float(st["std_db"])
            ax.interval_passages, ax.ppv_interval_coverage = self.coverage.coverage(f"{mo.sensor_id}/{ax.axis}")
        return m

    def passage_msg(self, po, comps=(), forces=None, intervals=None) -> PassageEvent:
        m = PassageEvent()
        m.header.stamp = to_stamp(po.t_start_s)
        m.passage_id, m.origin = po.passage_id, PassageEvent.ORIGIN_DETECTED
        m.vehicle, m.vehicle_score = po.vehicle, float(po.vehicle_score)
        m.speed, m.speed_uncertainty = float(po.speed_m_s), float(po.speed_uncertainty_m_s)
        m.speed_method, m.speed_note = po.speed_method, po.speed_note
        m.speed_source = po.speed_method  # deprecated alias for older readers
        m.defect.type = "none"
        m.start, m.end = to_stamp(po.t_start_s), to_stamp(po.t_end_s)
        by = {c.receiver: c for c in comps}
        nan = math.nan
        m.sensors = []
        for s, a, ppv, kb in po.sensors:
            c = by.get(f"{s}/{a}")
            pred, err = (c.predicted, c.error_db) if c else ({}, {})
            d = po.din45672_2.get(f"{s}/{a}", {})
            ev = bool(d.get("evaluated"))
            g = (lambda k: float(d[k]) if ev and d.get(k) is not None else nan)  # noqa: E731
            bands = list(d.get("third_octave_interval_db", {})) if ev else []
            ss = self.core.sensors.get(s)
            m.sensors.append(SensorPassageResult(
                kb_note=ss.kb_note if ss else "", din45672_2_evaluated=ev, din45672_2_range=d.get("working_range", ""),
                din45672_2_note=d.get("note", "") or ("" if d else "not evaluated (no samples buffered)"),
                t1=g("t1_s"), t2=g("t2_s"), t3=g("t3_s"), rms_t1=g("rms_t1_m_s"), rms_t2=g("rms_t2_m_s"),
                v_e=g("v_e_m_s"), l_ve=g("l_ve_db"), third_octave_hz=[float(b) for b in bands],
                third_octave_interval_db=[_f(d["third_octave_interval_db"][b]) for b in bands],
                third_octave_max_db=[_f(d["third_octave_max_db"][b]) for b in bands],
                sensor_id=s, axis=a, measured_ppv=ppv, predicted_ppv=float(pred.get("ppv", nan)),
                measured_kb_fmax=kb, predicted_kb_fmax=float(pred.get("kb_fmax", nan)),
                measured_vdb=float(po.vdb.get(f"{s}/{a}", nan)), predicted_vdb=float(pred.get("vdb", nan)),
                ppv_error_db=float(err.get("ppv", nan)), kb_fmax_error_db=float(err.get("kb_fmax", nan)),
                vdb_error_db=float(err.get("vdb", nan)), **interval_fields((intervals or {}).get(f"{s}/{a}"))))
        if forces is not None:
            m.defect = forces.defect
        return m

    def publish_diagnostics(self):
        now = time.monotonic()
        sts = []
        for sid, st in self.core.stats.items():
            silent = now - self.last_rx.get(sid, now)
            level, msg = OK, "ok"
            if silent > self.silence_timeout_s:
                level, msg = ERROR, f"no chunks for {silent:.1f} s"
            elif st.lost_chunks or st.invalid_chunks or st.rate_changes or not st.kb_valid:
                level, msg = WARN, "; ".join(st.notes[-2:]) or (
                    f"{st.lost_chunks} chunks lost, {st.invalid_chunks} invalid chunks excluded")
            sts.append(status(f"railvib comparator: sensor {sid}", level, msg, hardware_id=sid,
                              chunks=st.chunks, lost_chunks=st.lost_chunks, lost_in_transport=st.lost_in_transport,
                              lost_across_restarts=st.lost_across_restarts, restarts=st.restarts,
                              duplicates=st.duplicates, invalid_chunks=st.invalid_chunks,
                              gap_chunks=st.gap_chunks, rate_changes=st.rate_changes, sample_rate_hz=st.fs_hz,
                              kb_evaluated=st.kb_valid, silent_s=silent,
                              lag_behind_sample_clock_s=self.lag_s.get(sid, float("nan"))))
        for sid in self.core.known or ():
            if sid not in self.core.stats and now - self._t0 > self.silence_timeout_s:
                sts.append(status(f"railvib comparator: sensor {sid}", ERROR, "expected sensor never seen",
                                  hardware_id=sid))
        proc = np.array(self.proc_s[-1000:]) if self.proc_s else np.zeros(1)
        later = np.array(self.later_s[-1000:]) if self.later_s else np.zeros(1)
        self.later_s = self.later_s[-1000:]
        est = np.array(self.estimate_s[-100:]) if self.estimate_s else np.zeros(1)
        unknown = self.core.unknown
        sts.append(status("railvib comparator", WARN if unknown else OK,
                          f"unknown sensors: {sorted(unknown)}" if unknown else "ok",
                          chunks_received=self.received, sensor_topics=len(self.subs),
                          processing_mean_ms=float(proc.mean() * 1e3), processing_max_ms=float(proc.max() * 1e3),
                          deferred_mean_ms=float(later.mean() * 1e3), deferred_max_ms=float(later.max() * 1e3),
                          speed_estimates=len(self.estimate_s), speed_estimate_max_ms=float(est.max() * 1e3),
                          speed_vehicles=",".join(lay.vehicle_id for lay in self.core.layouts),
                          unknown_sensor_chunks=sum(unknown.values())))
        if self.snap is not None:
            sn = self.snapshots
            sts.append(status("railvib comparator: snapshots", WARN if sn["failed"] else OK,
                              sn["last_error"] or (f"last {sn['last']}" if sn["last"] else "none yet"),
                              written=sn["written"], incomplete=sn["incomplete"], failed=sn["failed"],
                              open=len(self.snap.pending), directory=str(self.snap_dir)))
        if self.site is not None:
            pr = self.predictions
            sts.append(status("railvib comparator: prediction", WARN if pr["failed"] else OK,
                              pr["last_error"] or f"site {self.site.name}", passages_compared=pr["compared"],
                              failures=pr["failed"], forces_of_unknown_passages=pr["unknown_passage"],
                              passages_with_interval=pr["intervals"], interval_samples=self.interval_samples))
        self.proc_s = self.proc_s[-1000:]
        self.pub_diag.publish(diagnostic_array(self, sts))


def snapshot_items(s) -> list:
    """A completed Snapshot → [(topic, serialized VibrationChunk, log time ns)]: every held chunk
    trimmed to its samples inside the window, stamped at its first kept sample (the sample clock)."""
    from rclpy.serialization import serialize_message
    items = []
    for topic, msg, i0, i1, t_first in s.items:
        c = VibrationChunk()
        for f in ("sensor_id", "kind", "quantity", "unit", "axes", "sample_rate", "sequence", "run_id", "flags",
                  "gap_samples"):
            setattr(c, f, getattr(msg, f))
        c.header.frame_id = msg.header.frame_id
        c.header.stamp = to_stamp(t_first)
        n = msg.samples_per_axis
        c.samples_per_axis = i1 - i0
        x = np.asarray(msg.samples, dtype=np.float32).reshape(len(msg.axes), n)[:, i0:i1]
        c.samples = x.ravel().tolist()
        if i0 > 0:                      # the samples before the window are not a gap of this chunk
            c.flags &= ~VibrationChunk.FLAG_GAP
            c.gap_samples = 0
        items.append((topic, serialize_message(c), c.header.stamp.sec * 1_000_000_000 + c.header.stamp.nanosec))
    return items


def interval_fields(iv) -> dict:
    """The SensorPassageResult fields of a ReceiverInterval (railvib.prediction.uncertainty; None: NaN)."""
    if iv is None:
        return dict(NO_INTERVAL)
    return dict(interval_confidence=float(iv.confidence), predicted_ppv_low=_f(iv.ppv_m_s[0]),
                predicted_ppv_high=_f(iv.ppv_m_s[1]), predicted_kb_fmax_low=_f(iv.kb_fmax[0]),
                predicted_kb_fmax_high=_f(iv.kb_fmax[1]), predicted_vdb_low=_f(iv.vdb[0]),
                predicted_vdb_high=_f(iv.vdb[1]), interval_largest_source=iv.largest_source,
                measured_ppv_inside_interval=bool(iv.inside))


def _f(x) -> float:
    return float("nan") if x is None else float(x)


def main(argv=None) -> int:
    # the worker threads (speed estimates, predictions, snapshots) hand the GIL back every
    # 0.5 ms instead of Python's 5 ms, so a chunk that arrives meanwhile is judged at once
    sys.setswitchinterval(5e-4)
    return spin_node(ComparatorNode, argv, name="comparator")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
