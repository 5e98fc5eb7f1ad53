"""``railvib play BAG``: republish a recorded bag on its original topics.

    railvib play BAG [--rate R | --fast] [--loop] [--topics /a,/b] [--start-offset S]
                     [--clock-hz 100] [--wait-subscribers 3]

- original timing (log time) × 1/rate, or ``--fast``: as fast as possible without dropping — the
  player waits for every reliable subscriber to acknowledge before it runs ahead;
- before the first message it waits (up to --wait-subscribers s) until every played topic has a
  subscriber, so nothing is published before discovery; at the end up to 30 s for every reliable
  subscriber to acknowledge (exit code 1, saying which topics, if one did not);
- every message plays, whatever metadata.yaml says the bag's start is (only --start-offset skips);
  compressed bags (per message or whole file, zstd) play decompressed;
- a topic whose type is not installed here is skipped with one warning, the rest plays;
- /clock (rosgraph_msgs/Clock) with the bag's time, for nodes started with use_sim_time;
- serialized messages are published as recorded (no decode / re-encode); any rosbag2 bag rosbags
  can open plays (MCAP or sqlite3, by any writer);
- the QoS recorded with a topic (MCAP channel metadata or metadata.yaml, either form) is offered
  again: transient local and best effort as recorded.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from railvib import topics as T
from railvib.io.bags import BagError, bag_info, iter_raw
from railvib.cli import Parser
from nodes import qos as Q
from nodes.ros_util import message_class, qos_for


def _qos(topic, offered):
    if topic.startswith("/railvib/") or topic in (T.DIAGNOSTICS,):
        return qos_for(topic)
    tl = any(str(o.get("durability", "")).lower() in ("transient_local", "1") for o in offered or [])
    rel = not any(str(o.get("reliability", "")).lower() in ("best_effort", "2") for o in offered or [])
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE if rel else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if tl else DurabilityPolicy.VOLATILE)


def main(argv=None) -> int:
    ap = Parser(prog="railvib play", description=__doc__.splitlines()[0])
    ap.add_argument("bag", help="the bag folder (rosbag2, MCAP) to play")
    ap.add_argument("--rate", type=float, default=1.0, help="playback rate factor [-] (2 = twice as fast; default 1)")
    ap.add_argument("--fast", action="store_true", help="as fast as possible, without dropping")
    ap.add_argument("--loop", action="store_true", help="play the bag again and again until Ctrl-C")
    ap.add_argument("--topics", help="comma-separated topics to play (default: all)")
    ap.add_argument("--start-offset", type=float, default=0.0, help="skip the first seconds of the bag [s] (default 0)")
    ap.add_argument("--clock-hz", type=float, default=100.0, help="rate of /clock [Hz] (default 100; 0: no /clock)")
    ap.add_argument("--wait-subscribers", type=float, default=3.0,
                    help="wait up to this long for a subscriber on every played topic before playing [s] (default 3)")
    args = ap.parse_args(argv)
    if not args.rate > 0:
        print("railvib play: --rate must be > 0", file=sys.stderr)
        return 2
    if not args.start_offset >= 0:
        print(f"railvib play: --start-offset {args.start_offset}: expected seconds >= 0", file=sys.stderr)
        return 2
    try:
        info = bag_info(args.bag, completeness=False)
    except BagError as exc:
        print(f"railvib play: {exc}", file=sys.stderr)
        return 2
    for p in info.problems:
        print(f"railvib play: warning: {p}", file=sys.stderr)
    wanted = [t for t in args.topics.split(",") if t] if args.topics else list(info.topics)
    unknown = [t for t in wanted if t not in info.topics]
    if unknown:
        print(f"railvib play: topics not in the bag: {unknown}; the bag has {sorted(info.topics)}", file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node("railvib_player")
    pubs = {}
    for name in wanted:
        t = info.topics[name]
        try:
            cls = message_class(t.type)
        except (ImportError, AttributeError, ValueError):
            print(f"railvib play: {name}: type {t.type} is not installed here; not played", file=sys.stderr)
            continue
        pubs[name] = node.create_publisher(cls, name, _qos(name, t.offered_qos))
    if not pubs:
        print(f"railvib play: {args.bag}: nothing to play: no topic of the bag has a type installed here",
              file=sys.stderr)
        node.destroy_node()
        rclpy.shutdown()
        return 2
    clock_pub = node.create_publisher(Clock, T.CLOCK, Q.CLOCK) if args.clock_hz > 0 else None
    t_end = time.monotonic() + args.wait_subscribers
    while time.monotonic() < t_end and any(p.get_subscription_count() == 0 for p in pubs.values()):
        rclpy.spin_once(node, timeout_sec=0.05)
    t_first = info.start_ns + int(args.start_offset * 1e9)  # timing reference [ns]
    published = 0
    code = 0
    try:
        while True:
            wall0 = time.monotonic()
            last_clock = 0.0
            since_ack = 0
            for topic, _type, t_ns, data in iter_raw(args.bag, list(pubs), info):
                if args.start_offset > 0 and t_ns < t_first:
                    continue
                if not args.fast:
                    due = wall0 + (t_ns - t_first) / 1e9 / args.rate
                    while True:
                        now = time.monotonic()
                        if clock_pub and now - last_clock >= 1.0 / args.clock_hz:
                            sim = t_first + int((now - wall0) * args.rate * 1e9)
                            clock_pub.publish(Clock(clock=_stamp(min(sim, t_ns))))
                            last_clock = now
                        if now >= due:
                            break
                        time.sleep(min(due - now, 1.0 / max(args.clock_hz, 1.0)))
                elif clock_pub:
                    clock_pub.publish(Clock(clock=_stamp(t_ns)))
                pubs[topic].publish(data)
                published += 1
                since_ack += 1
                if args.fast and since_ack >= 200:  # let reliable subscribers catch up: nothing is dropped
                    for p in pubs.values():
                        p.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
                    since_ack = 0
            unacked = _wait_acked(pubs, FINAL_ACK_WAIT_S)
            if unacked:
                print(f"railvib play: {', '.join(unacked)}: not every reliable subscriber acknowledged the "
                      f"messages within {FINAL_ACK_WAIT_S:g} s; some may not have arrived", file=sys.stderr)
                code = 1
            if not args.loop:
                break
    except KeyboardInterrupt:
        pass
    finally:
        print(f"railvib play: {published} messages published", file=sys.stderr)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


FINAL_ACK_WAIT_S = 30.0   # at the end, for reliable subscribers to acknowledge everything (a loaded machine)


def _wait_acked(pubs, timeout_s: float) -> list[str]:
    """Wait up to ``timeout_s`` in all for every publisher's reliable subscribers to acknowledge
    what it published → the topics still not acknowledged."""
    t_end = time.monotonic() + timeout_s
    left = []
    for name, p in pubs.items():
        rest = max(0.0, t_end - time.monotonic())
        if not p.wait_for_all_acked(rclpy.duration.Duration(seconds=rest)):
            left.append(name)
    return left


def _stamp(ns):
    from builtin_interfaces.msg import Time
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


if __name__ == "__main__":
    sys.exit(main())
