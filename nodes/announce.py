"""``railvib announce``: announce a passage (vehicle, speed, defect) on /railvib/passages.

    railvib announce --vehicle t2006 --speed-kmh 30 --defect pulse --height-mm 1 --length-mm 5
                     [--defect-id J12] [--wait-forces 30]

The simulator node answers with the predicted wheel/rail forces on /railvib/forces; with
``--wait-forces S`` this command waits for them and prints a one-line summary per wheelset.
"""
from __future__ import annotations

import sys
import time

from railvib.cli import Parser, nonnegative_float, number, parse_args, positive_float

SIMULATOR_STATUS = "railvib simulator"   # the simulator's DiagnosticStatus name


def _parser():
    ap = Parser(prog="railvib announce", description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="t2006", help="vehicle id of the simulator's config/vehicles (default t2006)")
    ap.add_argument("--speed-kmh", type=number(0, 360), required=True, help="speed [km/h], in (0, 360]")
    ap.add_argument("--defect", default="pulse", help="defect type (default pulse)")
    ap.add_argument("--height-mm", type=positive_float, default=1.0, help="defect height [mm] (default 1)")
    ap.add_argument("--length-mm", type=positive_float, default=5.0, help="defect length [mm] (default 5)")
    ap.add_argument("--defect-id", default="", help="the defect's id in the announcement (default: empty)")
    ap.add_argument("--wait-forces", type=nonnegative_float, default=0.0,
                    help="wait up to this long for the predicted forces [s] (default 0: do not wait)")
    return ap


def refusal(diagnostic_array, passage_id: str) -> str | None:
    """The simulator's reason for failing ``passage_id`` in a DiagnosticArray, or None."""
    for st in diagnostic_array.status:
        if st.name == SIMULATOR_STATUS and any(kv.key == "failed_passage_id" and kv.value == passage_id
                                               for kv in st.values):
            return st.message
    return None


def main(argv=None) -> int:
    args = parse_args(_parser(), argv)
    if isinstance(args, int):
        return args
    from railvib.physics.defects import DEFECT_TYPES, Defect
    if args.defect not in DEFECT_TYPES:
        print(f"railvib announce: --defect {args.defect!r}: expected one of {', '.join(DEFECT_TYPES)}", file=sys.stderr)
        return 2
    try:  # the defect as the simulator will build it; the vehicle is the simulator's config
        Defect(args.defect, args.height_mm * 1e-3, args.length_mm * 1e-3)
    except ValueError as exc:
        print(f"railvib announce: --height-mm {args.height_mm:g} --length-mm {args.length_mm:g}: {exc}",
              file=sys.stderr)
        return 2
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from railvib_msgs.msg import PassageEvent, WheelRailForce

    from railvib import topics
    from nodes import qos
    from nodes.ros_util import to_stamp
    rclpy.init()
    node = rclpy.create_node("railvib_announce")
    got, refused = [], []
    now = time.time()
    pid = f"announced-{now:.3f}"

    def on_diagnostics(arr):
        why = refusal(arr, pid)
        if why is not None and not refused:
            refused.append(why)
    node.create_subscription(WheelRailForce, topics.FORCES, got.append, qos.FORCES)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.DIAGNOSTICS)
    pub = node.create_publisher(PassageEvent, topics.PASSAGES, qos.PASSAGES)
    m = PassageEvent()
    m.header.stamp = to_stamp(now)
    m.passage_id = pid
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
    # wait for the forces (--wait-forces), or 1 s for the simulator to refuse the request
    t_end = time.monotonic() + max(args.wait_forces, 1.0)
    while time.monotonic() < t_end and not refused and not (
            args.wait_forces > 0 and any(f.passage_id == m.passage_id for f in got)):
        rclpy.spin_once(node, timeout_sec=0.05)
    mine = [f for f in got if f.passage_id == m.passage_id]
    if refused and not mine:
        print(f"railvib announce: the simulator refused {m.passage_id}: {refused[0]}", file=sys.stderr)
        code = 2
    elif args.wait_forces > 0 and not mine:
        print(f"railvib announce: no forces received within {args.wait_forces:g} s (is a simulator running?)",
              file=sys.stderr)
        code = 1
    if args.wait_forces > 0:
        for f in mine:
            print(f"static wheel load {f.static_wheel_load / 1e3:.2f} kN")
            for w in f.wheelsets:
                print(f"  {w.index}: {w.name}: impact at {w.impact_time:.3f} s, peak {w.peak_force / 1e3:.1f} kN")
    node.destroy_node()
    rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
