"""simulator node: a passage (vehicle, speed, defect) → predicted wheel/rail forces on /railvib/forces.

Subscribes to /railvib/passages. For each PassageEvent it simulates the vehicle crossing the
defect (railvib.physics.simulate_passage) and publishes a WheelRailForce: one force history per
wheelset, front first, resampled to ``output_rate_hz`` (railvib.signal.resample: exact rate,
anti-aliased; the true peak of each wheelset is in ``peak_force``). What the event does not say
is taken from the parameters: a detected passage carries the speed and vehicle the comparator
estimated from its axle impacts (speed_method axle_spacing); where it has none (nominal, NaN) the
line's vehicle and nominal speed are used, and the message says which values were used. Results are cached by
(vehicle, track, speed, defect); compute time and cache use are on /diagnostics. The simulation
runs in a worker thread, so the node keeps answering while it computes.

Parameters: vehicle ("t2006"), track ("ballasted"), speed_kmh (30.0), defect_type ("pulse"),
defect_height_mm (1.0), defect_length_mm (5.0), defect_id (""), output_rate_hz (4096.0),
cache_size (64), use_detected (true: also predict for detected passages), site_file (""),
error_hold_s (60.0). A request that fails (unknown vehicle, bad defect, ...) is answered on
/diagnostics at once: level ERROR, the reason as the message, the passage in ``failed_passage_id``
(``railvib announce`` prints it); the level returns to OK with the next good request or after
``error_hold_s``.

With a ``site_file`` (config/sites/*.yaml: the defect, the receivers and their measured transfer
mobilities) the node completes the hybrid prediction: the predicted velocity at each receiver,
v = IDFT(M · DFT(F_dyn)) with F_dyn over both rails (:func:`site_prediction`: the pipeline of
``railvib predict``, railvib.prediction.predict, at ``output_rate_hz``), its PPV and KB_Fmax
go into a PassageEvent with the same passage id (measured values copied from the detected
passage), and a predicted exceedance of the DIN 4150-3 guideline value is published as a
VibrationAlarm with source PREDICTED.
"""
from __future__ import annotations

import math
import queue
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from railvib_msgs.msg import ForceHistory, PassageEvent, SensorPassageResult, VibrationAlarm, WheelRailForce

from railvib import topics
from railvib.node_specs import NODE_PARAMETERS
from nodes import qos
from nodes.ros_util import (ERROR, NO_INTERVAL, OK, WARN, alarm_msg, declare, diagnostic_array, from_stamp, spin_node, status,
                             to_stamp)

PARAMETERS = NODE_PARAMETERS["simulator"]


def site_prediction(forces, site, fs_hz: float):
    """(ForceRecord at fs_hz [Hz], receiver names, velocity [m/s] [n_site_receivers, n]) of a
    PassageResult (or its ForceRecord) at a site's receivers: the node's prediction, no DDS — the
    core pipeline of railvib predict (force_record → predict_passage)."""
    from railvib.prediction.predict import force_record, predict_passage
    rec = force_record(forces, fs_hz)
    _t, v = predict_passage(rec, site.prediction_mobility)
    return rec, [r.name for r in site.receivers], v[site.mobility_rows()]


class Simulator(Node):
    def __init__(self):
        super().__init__("simulator")
        self.name_for_errors = f"simulator {self.get_name()}"
        self.p = declare(self, PARAMETERS)
        for name, ok, expected in (("speed_kmh", 0 < self.p["speed_kmh"] <= 360, "a speed in (0, 360] km/h"),
                                   ("output_rate_hz", self.p["output_rate_hz"] >= 200, "a rate >= 200 Hz"),
                                   ("cache_size", self.p["cache_size"] >= 1, "an integer >= 1"),
                                   ("error_hold_s", self.p["error_hold_s"] >= 0, "a duration >= 0 s")):
            if not ok:  # NaN too
                raise ValueError(f"parameter '{name}': expected {expected}, got {self.p[name]!r}")
        from railvib.physics import Defect, load_track, load_vehicle
        self.vehicle = load_vehicle(self.p["vehicle"])   # validates the defaults at start
        self.track = load_track(self.p["track"])
        Defect(self.p["defect_type"], self.p["defect_height_mm"] * 1e-3, self.p["defect_length_mm"] * 1e-3)
        self.site = None
        if self.p["site_file"]:
            from railvib.prediction.site import load_site
            self.site = load_site(self.p["site_file"])
        self.pub = self.create_publisher(WheelRailForce, topics.FORCES, qos.FORCES)
        self.pub_passage = self.create_publisher(PassageEvent, topics.PASSAGES, qos.PASSAGES)
        self.pub_alarm = self.create_publisher(VibrationAlarm, topics.ALARMS, qos.ALARMS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_subscription(PassageEvent, topics.PASSAGES, self.on_passage, qos.PASSAGES)
        self.create_timer(1.0, self.publish_diagnostics)
        self.cache = {}
        self.jobs = queue.Queue()
        self.done_q = queue.Queue()
        self.stats = {"requests": 0, "computed": 0, "cache_hits": 0, "failed": 0, "skipped": 0,
                      "last_compute_s": 0.0, "max_compute_s": 0.0, "last_error": "", "failed_passage_id": ""}
        self.failing_since = None   # monotonic time of the last failure not yet followed by a good request
        self.seen = set()
        self.incoming = {}
        self.speed_sd = {}          # passage_id → the speed's standard uncertainty [m/s] of its request
        self.worker = threading.Thread(target=self._work, daemon=True)
        self.worker.start()

    # -------------------------------------------------------------------------------------------
    def on_passage(self, m: PassageEvent):
        if m.passage_id in self.seen:
            return
        self.seen.add(m.passage_id)
        if m.origin == PassageEvent.ORIGIN_DETECTED and not self.p["use_detected"]:
            self.stats["skipped"] += 1
            return
        vehicle = m.vehicle or self.p["vehicle"]
        speed = m.speed if math.isfinite(m.speed) and m.speed > 0 else self.p["speed_kmh"] / 3.6
        if m.defect.type and m.defect.type != "none":
            d = (m.defect.type, m.defect.height, m.defect.length, m.defect.id, m.defect.position,
                 m.defect.rails or "both")
        elif self.site is not None:
            sd = self.site.defect
            d = (sd["type"], sd["height_m"], sd["length_m"], sd["id"], sd["position_m"], sd.get("rails", "both"))
        else:
            d = (self.p["defect_type"], self.p["defect_height_mm"] * 1e-3, self.p["defect_length_mm"] * 1e-3,
                 self.p["defect_id"], 0.0, "both")
        self.stats["requests"] += 1
        self.incoming[m.passage_id] = m
        self.speed_sd[m.passage_id] = (float(m.speed_uncertainty) if math.isfinite(m.speed) and m.speed > 0
                                       and math.isfinite(m.speed_uncertainty) else math.nan)
        self.jobs.put((m.passage_id, from_stamp(m.start) if m.start.sec or m.start.nanosec else time.time(),
                       vehicle, speed, d))

    def _work(self):
        from railvib.physics import Defect, simulate_passage
        from railvib.prediction.predict import force_record
        while True:
            pid, t0, vehicle, speed, d = self.jobs.get()
            key = (vehicle, self.p["track"], round(speed, 4), d[0], round(d[1], 7), round(d[2], 7), d[5])
            try:
                res = self.cache.get(key)
                if res is None:
                    t = time.perf_counter()
                    res = simulate_passage(vehicle, self.p["track"], Defect(d[0], d[1], d[2], rails=d[5]), speed)
                    dt = time.perf_counter() - t
                    self.stats["computed"] += 1
                    self.stats["last_compute_s"] = dt
                    self.stats["max_compute_s"] = max(self.stats["max_compute_s"], dt)
                    if len(self.cache) >= self.p["cache_size"]:
                        self.cache.pop(next(iter(self.cache)))
                    self.cache[key] = res
                else:
                    self.stats["cache_hits"] += 1
                rec = force_record(res, self.p["output_rate_hz"])
            except Exception as exc:  # bad request: answered with the reason, the node goes on
                self.done_q.put((pid, t0, vehicle, speed, d, None, None, None, str(exc).replace("\n", " ")))
                continue
            pred, error = None, ""
            if self.site is not None:
                try:
                    pred = site_prediction(rec, self.site, rec.fs_hz)[1:]
                except Exception as exc:  # the forces are still published
                    error = f"prediction: {exc}".replace("\n", " ")
            self.done_q.put((pid, t0, vehicle, speed, d, res, rec, pred, error))

    def work(self):
        try:
            pid, t0, vehicle, speed, d, res, rec, pred, error = self.done_q.get(timeout=0.02)
        except queue.Empty:
            return
        if error:
            self.failed(pid, error)
        else:
            self.failing_since = None   # a good request: /diagnostics back to OK
        if res is None:
            return
        self.pub.publish(self.to_msg(pid, t0, vehicle, speed, d, res, rec))
        if pred is not None:
            self.predict(pid, vehicle, speed, d, res, rec.fs_hz, *pred)
        self.get_logger().info(f"passage {pid}: {vehicle} at {speed * 3.6:.1f} km/h over {d[0]} "
                               f"{d[1] * 1e3:g} mm x {d[2] * 1e3:g} mm: peak {res.peak_force_n.max() / 1e3:.1f} kN")

    def to_msg(self, pid, t0, vehicle, speed, d, res, rec) -> WheelRailForce:
        """The message of a passage: rec (its ForceRecord at output_rate_hz) as the histories."""
        m = WheelRailForce()
        m.header.stamp = to_stamp(t0)
        m.header.frame_id = d[3] or "defect"
        m.passage_id, m.vehicle, m.speed = pid, vehicle, float(speed)
        m.defect.type, m.defect.height, m.defect.length = d[0], float(d[1]), float(d[2])
        m.defect.id, m.defect.position, m.defect.rails = d[3], float(d[4]), d[5]
        m.rails = d[5]
        m.track = self.p["track"]
        m.speed_uncertainty = self.speed_sd.pop(pid, math.nan)
        m.sample_rate = float(rec.fs_hz)
        m.static_wheel_load = float(np.mean(res.static_wheel_load_n))
        per_wheelset = 1 if res.contacts_per_row == 2 else 2  # rows per wheelset: half vehicle, two rails
        m.wheelsets = [ForceHistory(name=n, index=i // per_wheelset, impact_time=float(res.impact_time_s[i]),
                                    peak_force=float(res.peak_force_n[i]), rail=res.rails[i],
                                    force=rec.force_n[i].astype(np.float32))
                       for i, n in enumerate(res.wheelset_names)]
        return m

    def predict(self, pid, vehicle, speed, d, res, fs, names, v):
        """Hybrid prediction at the site's receivers (v [m/s] at fs [Hz] from site_prediction)
        → PassageEvent (+ predicted alarms)."""
        from railvib.evaluation import EvaluationSettings
        from railvib.prediction.predicted_alarm import predicted_alarm
        from railvib.signal.meter import analyze_record
        site = self.site
        metr = analyze_record(v, fs, names)
        src = self.incoming.pop(pid, None)
        out = PassageEvent()
        if src is not None:
            out.header, out.origin, out.start, out.end = src.header, src.origin, src.start, src.end
        else:
            out.header.stamp = out.start = out.end = to_stamp(time.time())
        out.passage_id, out.vehicle, out.speed = pid, vehicle, float(speed)
        measured = src is not None and math.isfinite(src.speed)
        out.speed_source = src.speed_source if measured else "nominal"
        out.speed_method = (src.speed_method or src.speed_source) if measured else "nominal"
        if src is not None:
            out.speed_uncertainty, out.vehicle_score, out.speed_note = (src.speed_uncertainty, src.vehicle_score,
                                                                        src.speed_note)
        else:
            out.speed_uncertainty = out.vehicle_score = math.nan
        out.defect.type, out.defect.height, out.defect.length, out.defect.id = d[0], float(d[1]), float(d[2]), d[3]
        out.defect.rails = d[5]
        measured = {(s.sensor_id, s.axis): s for s in (src.sensors if src is not None else [])}
        t0 = from_stamp(out.start)
        for r, name in zip(site.receivers, names):
            mm = measured.get((r.sensor_id, r.axis))
            out.sensors.append(SensorPassageResult(
                sensor_id=r.sensor_id, axis=r.axis,
                measured_ppv=mm.measured_ppv if mm else math.nan, predicted_ppv=metr[name].ppv_m_s,
                measured_kb_fmax=mm.measured_kb_fmax if mm else math.nan, predicted_kb_fmax=metr[name].kb_fmax,
                **NO_INTERVAL))
            ev = EvaluationSettings(line=site.line, location=r.location)
            al = predicted_alarm(name, metr[name].ppv_m_s, metr[name].dominant_frequency_hz, ev,
                                 f"{vehicle} at {speed * 3.6:.0f} km/h over {d[0]} {d[1] * 1e3:g} mm")
            if al is not None:
                # the detected passage starts at the first impact: align the force record on it
                self.pub_alarm.publish(alarm_msg(al, r.sensor_id, r.axis, pid,
                                                 t0 + metr[name].peak_time_s - float(res.impact_time_s[0])))
        self.seen.add(pid)
        self.pub_passage.publish(out)
        self.get_logger().info("predicted: " + ", ".join(f"{n} PPV {metr[n].ppv_mm_s:.2f} mm/s" for n in names))

    def failed(self, pid: str, error: str):
        """A request that failed: logged, counted, and answered at once on /diagnostics (ERROR, the
        reason as the message, ``failed_passage_id``), which ``railvib announce`` prints."""
        self.stats["failed"] += 1
        self.stats["last_error"] = f"passage {pid}: {error}"
        self.stats["failed_passage_id"] = pid
        self.failing_since = time.monotonic()
        self.get_logger().error(self.stats["last_error"])
        self.publish_diagnostics()

    def level(self) -> int:
        """ERROR from a failed request until the next good one or for ``error_hold_s``; WARN with a
        queue; else OK."""
        if self.failing_since is not None and time.monotonic() - self.failing_since < self.p["error_hold_s"]:
            return ERROR
        return WARN if self.jobs.qsize() > 2 else OK

    def publish_diagnostics(self):
        s = self.stats
        level = self.level()
        self.pub_diag.publish(diagnostic_array(self, [status(
            "railvib simulator", level, s["last_error"] if level == ERROR else "ok", hardware_id=self.p["vehicle"],
            queue=self.jobs.qsize(), requests=s["requests"], computed=s["computed"], cache_hits=s["cache_hits"],
            failed=s["failed"], skipped=s["skipped"], last_compute_s=s["last_compute_s"],
            max_compute_s=s["max_compute_s"], cache_entries=len(self.cache), last_error=s["last_error"],
            failed_passage_id=s["failed_passage_id"])]))


def main(argv=None) -> int:
    return spin_node(Simulator, argv, name="simulator")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
