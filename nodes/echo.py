"""Print messages of railvib topics as JSON lines (the form msgs_json/ describes).

    railvib echo /railvib/alarms [/railvib/passages ...] [--count N] [--timeout S]

One line per message: {"topic": ..., "type": ..., "t_rx": <receive time, epoch s>, "msg": {...}}. Uses the
topic's own QoS (nodes/qos.py), so transient-local topics deliver their history
to a late subscriber. This is also the starting point for an alarm subscriber.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from railvib import topics
from railvib.io.msg_schema import to_json
from nodes.ros_util import message_class, qos_for


class Echo(Node):
    def __init__(self, topic_names, count, out=sys.stdout):
        super().__init__("railvib_echo")
        self.count = count
        self.received = 0
        self.out = out
        self.done = False
        self._subs = []
        for topic in topic_names:
            type_name = topics.TOPIC_TYPES.get(topic) or (
                topics.SENSOR_TYPE if topic.startswith(topics.SENSOR_PREFIX) else None)
            if type_name is None:
                raise ValueError(f"topic {topic}: not a railvib topic, expected one of "
                                 f"{sorted(topics.TOPIC_TYPES)} or {topics.SENSOR_PREFIX}<id>")
            cls = message_class(type_name)
            self._subs.append(self.create_subscription(
                cls, topic, lambda m, t=topic, n=type_name: self._on(t, n, m), qos_for(topic)))

    def _on(self, topic, type_name, msg):
        line = {"topic": topic, "type": type_name, "t_rx": time.time(), "msg": to_json(msg, type_name)}
        self.out.write(json.dumps(line) + "\n")
        self.out.flush()
        self.received += 1
        if self.count and self.received >= self.count:
            self.done = True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="railvib echo", description=__doc__.splitlines()[0])
    ap.add_argument("topics", nargs="+")
    ap.add_argument("--count", type=int, default=0, help="exit after N messages (0: never)")
    ap.add_argument("--timeout", type=float, default=0.0, help="exit after S seconds (0: never)")
    args = ap.parse_args(argv)
    rclpy.init()
    try:
        node = Echo(args.topics, args.count)
    except ValueError as exc:
        print(f"railvib echo: {exc}", file=sys.stderr)
        rclpy.shutdown()
        return 2
    t_end = time.monotonic() + args.timeout if args.timeout else None
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt))
    try:
        while rclpy.ok() and not node.done and (t_end is None or time.monotonic() < t_end):
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0 if (not args.count or node.received >= args.count) else 1


if __name__ == "__main__":
    sys.exit(main())
