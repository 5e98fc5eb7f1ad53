"""Print messages of any topic as JSON lines (for railvib's types, the form msgs_json/ describes).

    railvib echo /railvib/alarms [/chatter ...] [--count N] [--timeout S]

One line per message: {"topic": ..., "type": ..., "t_rx": <receive time, epoch s>, "msg": {...}}.
railvib's topics use their own QoS (nodes/qos.py), so transient-local topics deliver their history
to a late subscriber. Any other topic: its type is taken from the ROS graph once a publisher
appears (and imported if installed here: otherwise exit 2, saying so), its QoS matched to what the
publishers offer (reliable and transient local when all of them are). This is also the starting
point for an alarm subscriber.
"""
from __future__ import annotations

import json
import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from railvib import topics
from railvib.io.msg_schema import to_json
from railvib.cli import Parser
from nodes.ros_util import message_class, qos_for


class Echo(Node):
    def __init__(self, topic_names, count, out=sys.stdout):
        super().__init__("railvib_echo")
        self.count = count
        self.received = 0
        self.out = out
        self.done = False
        self._subs = []
        self.pending = []   # topics whose type comes from the graph, not seen yet
        for topic in topic_names:
            type_name = topics.TOPIC_TYPES.get(topic) or (
                topics.SENSOR_TYPE if topic.startswith(topics.SENSOR_PREFIX) else None)
            if type_name is None:
                self.pending.append(topic)
            else:
                self._subscribe(topic, type_name, qos_for(topic))

    def _subscribe(self, topic, type_name, qos):
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            raise ValueError(f"topic {topic}: type {type_name} is not installed here (no Python module "
                             f"{type_name.rsplit('/', 1)[0].replace('/', '.')}); it cannot be echoed") from None
        self._subs.append(self.create_subscription(
            cls, topic, lambda m, t=topic, n=type_name: self._on(t, n, m), qos))

    def resolve(self):
        """Subscribe to the pending topics that have appeared on the graph (ValueError: type not installed)."""
        if not self.pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in [t for t in self.pending if graph.get(t)]:
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher's QoS
            types = graph[topic]
            if len(types) > 1:
                print(f"railvib echo: {topic}: published with several types {types}; echoing {types[0]}",
                      file=sys.stderr)
            rel = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            tl = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE if rel else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if tl else DurabilityPolicy.VOLATILE)
            self.pending.remove(topic)
            self._subscribe(topic, types[0], qos)
            print(f"railvib echo: {topic}: {types[0]}, {'reliable' if rel else 'best_effort'}, "
                  f"{'transient_local' if tl else 'volatile'} (as offered by {len(infos)} publisher"
                  f"{'s' if len(infos) > 1 else ''})", file=sys.stderr)

    def _on(self, topic, type_name, msg):
        line = {"topic": topic, "type": type_name, "t_rx": time.time(), "msg": to_json(msg, type_name)}
        self.out.write(json.dumps(line) + "\n")
        self.out.flush()
        self.received += 1
        if self.count and self.received >= self.count:
            self.done = True


def main(argv=None) -> int:
    ap = Parser(prog="railvib echo", description=__doc__.splitlines()[0])
    ap.add_argument("topics", nargs="+", help="railvib topics to print (e.g. /railvib/alarms)")
    ap.add_argument("--count", type=int, default=0, help="exit after this many messages [-] (default 0: never)")
    ap.add_argument("--timeout", type=float, default=0.0, help="exit after this long [s] (default 0: never)")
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
    if node.pending:
        print(f"railvib echo: waiting for a publisher of {', '.join(node.pending)}", file=sys.stderr)
    code = None
    executor = SingleThreadedExecutor()  # kept with the node (rclpy.spin_once re-adds it every call)
    executor.add_node(node)
    try:
        while rclpy.ok() and not node.done and (t_end is None or time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.05)
            node.resolve()
    except ValueError as exc:
        print(f"railvib echo: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if code is None and node.pending:
        print(f"railvib echo: no publisher of {', '.join(node.pending)} appeared within {args.timeout} s",
              file=sys.stderr)
    return code if code is not None else 0 if (not args.count or node.received >= args.count) else 1


if __name__ == "__main__":
    sys.exit(main())
