"""``railvib announce``: announce a passage (vehicle, speed, defect) on /railvib/passages.

    railvib announce --vehicle t2006 --speed-kmh 30 --defect pulse --height-mm 1 --length-mm 5
                     [--defect-id J12] [--wait-forces 30]

The simulator node answers with the predicted wheel/rail forces on /railvib/forces; with
``--wait-forces S`` this command waits for them and prints a one-line summary per wheelset.
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy
from railvib_msgs.msg import PassageEvent, WheelRailForce

from railvib import topics
from nodes import qos
from nodes.ros_util import to_stamp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="railvib announce", description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="t2006")
    ap.add_argument("--speed-kmh", type=float, required=True)
    ap.add_argument("--defect", default="pulse")
    ap.add_argument("--height-mm", type=float, default=1.0)
    ap.add_argument("--length-mm", type=float, default=5.0)
    ap.add_argument("--defect-id", default="")
    ap.add_argument("--wait-forces", type=float, default=0.0, help="wait up to S seconds for the predicted forces")
    args = ap.parse_args(argv)
    if not (0 < args.speed_kmh <= 360):
        print(f"railvib announce: --speed-kmh {args.speed_kmh}: expected 0 < v <= 360", file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node("railvib_announce")
    got = []
    node.create_subscription(WheelRailForce, topics.FORCES, got.append, qos.FORCES)
    pub = node.create_publisher(PassageEvent, topics.PASSAGES, qos.PASSAGES)
    now = time.time()
    m = PassageEvent()
    m.header.stamp = to_stamp(now)
    m.passage_id = f"announced-{now:.3f}"
    m.origin = PassageEvent.ORIGIN_ANNOUNCED
    m.vehicle, m.speed, m.speed_source = args.vehicle, args.speed_kmh / 3.6, "announced"
    m.defect.type, m.defect.height, m.defect.length = args.defect, args.height_mm * 1e-3, args.length_mm * 1e-3
    m.defect.id = args.defect_id
    m.start = m.end = to_stamp(now)
    t_end = time.monotonic() + 5.0
    while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    pub.publish(m)
    print(f"announced {m.passage_id}", flush=True)
    code = 0
    if args.wait_forces > 0:
        t_end = time.monotonic() + args.wait_forces
        while time.monotonic() < t_end and not any(f.passage_id == m.passage_id for f in got):
            rclpy.spin_once(node, timeout_sec=0.1)
        mine = [f for f in got if f.passage_id == m.passage_id]
        if not mine:
            print("railvib announce: no forces received (is a simulator running?)", file=sys.stderr)
            code = 1
        for f in mine:
            print(f"static wheel load {f.static_wheel_load / 1e3:.2f} kN")
            for w in f.wheelsets:
                print(f"  {w.index}: {w.name}: impact at {w.impact_time:.3f} s, peak {w.peak_force / 1e3:.1f} kN")
    else:
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
