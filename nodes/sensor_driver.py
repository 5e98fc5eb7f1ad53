"""sensor_driver node: one data-acquisition device → /railvib/sensors/<id> (VibrationChunk).

Parameters:
  sensors_file (string, required)   config/sensors/*.yaml of this device
  diagnostics_period_s (double, 1)  period of /diagnostics
  exit_when_done (bool, true)       a finished file replay ends the node (exit code 0)
  state_path (string, "")           file replays and sim worlds: the position, to resume after a restart

A device that cannot start exits with code 2 and one line naming the sensors file and field.

Device code, calibration and chunking live in railvib.acquisition; this node only converts
chunks to messages and reports health on /diagnostics.
"""
from __future__ import annotations

import secrets
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from railvib_msgs.msg import VibrationChunk

from railvib import topics
from railvib.node_specs import NODE_PARAMETERS
from railvib.acquisition.config import load_device_config
from railvib.acquisition.driver import Acquisition
from nodes import qos
from nodes.ros_util import ERROR, OK, WARN, declare, diagnostic_array, spin_node, status, to_stamp

KIND = {"geophone": VibrationChunk.KIND_GEOPHONE, "accelerometer": VibrationChunk.KIND_ACCELEROMETER}

PARAMETERS = NODE_PARAMETERS["sensor_driver"]


class SensorDriver(Node):
    def __init__(self):
        super().__init__("sensor_driver")
        self.name_for_errors = f"sensor_driver {self.get_name()}"
        p = declare(self, PARAMETERS)
        self.cfg = load_device_config(p["sensors_file"])
        self.exit_when_done = p["exit_when_done"]
        self.acq = Acquisition(self.cfg, state_path=p["state_path"])
        self.run_id = secrets.randbits(63) | 1    # VibrationChunk.run_id: one per process
        self.pubs = {s.id: self.create_publisher(VibrationChunk, topics.sensor_topic(s.id), qos.SENSOR)
                     for s in self.cfg.sensors}
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)
        self.acq.start()
        self.done = False
        self.exit_code = 0
        self.published = 0
        self._os_dropped_reported = 0
        self.get_logger().info(f"device {self.cfg.device}: {len(self.cfg.sensors)} sensors, "
                               f"backend {self.cfg.backend['type']}")
        if self.acq.resumed_at_s is not None:
            self.get_logger().info(f"replay resumed at t = {self.acq.resumed_at_s:.6f} s ({p['state_path']})")
        if self.acq.state_note:
            self.get_logger().warning(self.acq.state_note)

    def work(self):
        for chunk in self.acq.step(0.005):
            self.pubs[chunk.sensor_id].publish(self.to_msg(chunk))
            self.published += 1
        if self.acq.backend.finished and self.exit_when_done:
            self.publish_diagnostics()
            self.get_logger().info(f"replay finished: {self.published} chunks published")
            self.done = True

    def to_msg(self, c) -> VibrationChunk:
        s = self.acq.sensors[c.sensor_id]
        m = VibrationChunk()
        m.header.stamp = to_stamp(c.t0_s)
        m.header.frame_id = s.location
        m.sensor_id = c.sensor_id
        m.kind = KIND[s.kind]
        m.quantity, m.unit = "velocity", "m/s"
        m.axes = [a.axis for a in s.axes]
        m.sample_rate = float(c.fs_hz)
        m.sequence = c.sequence
        m.run_id = self.run_id
        m.samples_per_axis = c.samples.shape[1]
        m.samples = np.ascontiguousarray(c.samples, dtype=np.float32).ravel()
        m.flags = c.flags
        m.gap_samples = c.gap_samples
        return m

    def publish_diagnostics(self):
        sts = []
        silence = self.cfg.silence_timeout_s
        for h in self.acq.health():
            level, msg = OK, "ok"
            if h.silent_s > silence and not self.acq.backend.finished:
                level, msg = ERROR, f"silent for {h.silent_s:.1f} s"
            elif h.invalid_chunks or h.gaps or h.clipped_chunks or h.rate_changes:
                level, msg = WARN, (f"{h.gaps} gaps ({h.gap_samples} samples), {h.clipped_chunks} clipped, "
                                    f"{h.invalid_chunks} invalid chunks, {h.rate_changes} rate changes")
            sts.append(status(f"railvib sensor {h.sensor_id}", level, msg, hardware_id=self.cfg.device,
                              sample_rate_hz=h.sample_rate_hz, throughput_hz=h.throughput_hz, chunks=h.chunks, gaps=h.gaps, gap_samples=h.gap_samples,
                              clipped_chunks=h.clipped_chunks, invalid_chunks=h.invalid_chunks,
                              silent_s=h.silent_s, rate_changes=h.rate_changes,
                              late_samples_dropped=h.late_samples_dropped))
        c = self.acq.backend.counters
        level = WARN if (c.malformed or c.unknown_channel or self.acq.unknown_channels or c.dropped
                         or c.notes.get("file_problems") or c.clock_jumps) else OK
        if c.notes.get("connected") is False:   # a SeedLink server or audio device that is gone
            level = ERROR
        msg = c.last_error or (f"data of channels not in the sensors file ignored: {sorted(self.acq.unknown_channels)}"
                               if self.acq.unknown_channels else "ok")
        if c.os_dropped > self._os_dropped_reported:  # the kernel dropped datagrams since the last report
            lost = c.os_dropped - self._os_dropped_reported
            self._os_dropped_reported = c.os_dropped
            level, msg = WARN, f"{lost} datagrams dropped by the OS (receive buffer full); {c.os_dropped} in all"
            self.get_logger().warning(msg)
        extra = {f"dropped_{k}": v for k, v in sorted(c.dropped.items())}
        if self.acq.state_note:
            extra["state_note"] = self.acq.state_note
        sts.append(status(f"railvib device {self.cfg.device}", level, msg, hardware_id=self.cfg.device, backend=self.cfg.backend["type"],
                          packets=c.packets, malformed=c.malformed,
                          unknown_channel=c.unknown_channel + sum(self.acq.unknown_channels.values()),
                          os_dropped_datagrams=c.os_dropped, sender_clock_jumps=c.clock_jumps, **extra,
                          **{k: v for k, v in c.notes.items()}))
        self.diag_pub.publish(diagnostic_array(self, sts))

    def close(self):
        self.acq.stop()


def main(argv=None) -> int:
    return spin_node(SensorDriver, argv, name="sensor_driver")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
