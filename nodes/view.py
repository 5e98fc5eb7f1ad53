"""railvib view: the live view in the browser, a node that serves one page over HTTP + WebSocket.

    railvib view [--port 8080] [--host 127.0.0.1] [--token T]

Subscribes to /railvib/metrics, /railvib/alarms (with their transient-local history),
/railvib/passages, /diagnostics and every /railvib/preview/<id> that appears on the graph; the
state (railvib.view.state) is pushed to each page every 250 ms. Beyond the loopback (``--host
0.0.0.0``, a tablet on site) a token is required and every request must carry it. Publishes its own
/diagnostics ("railvib view": clients, pushes, messages in). In a campaign: node type ``view``.
"""
from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from railvib_msgs.msg import PassageEvent, VibrationAlarm, VibrationMetrics, VibrationPreview

from railvib import topics
from railvib.cli import Parser, number, parse_args, positive_float
from railvib.io.msg_schema import to_json
from railvib.node_specs import NODE_PARAMETERS
from railvib.view.server import ViewServer
from railvib.view.state import ViewState
from nodes import qos
from nodes.ros_util import OK, declare, diagnostic_array, spin_node, status

#: previews are a picture: best effort matches any publisher, a lost one is not missed
PREVIEW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)


class View(Node):
    def __init__(self, overrides=()):
        super().__init__("railvib_view", parameter_overrides=list(overrides))
        self.p = declare(self, NODE_PARAMETERS["view"])
        if not 0 <= self.p["port"] <= 65535:
            raise ValueError(f"parameter 'port': expected 0..65535, got {self.p['port']}")
        for k in ("history_s", "waveform_s"):
            if not self.p[k] > 0:
                raise ValueError(f"parameter '{k}': expected a number > 0 [s], got {self.p[k]}")
        self.state = ViewState(history_s=self.p["history_s"], waveform_s=self.p["waveform_s"])
        self.server = ViewServer(self.state, self.p["host"], self.p["port"], self.p["token"],
                                 log=lambda text: self.get_logger().warning(text))
        self._subs = [
            self._sub(VibrationMetrics, topics.METRICS, qos.METRICS, self.state.on_metrics),
            self._sub(VibrationAlarm, topics.ALARMS, qos.ALARMS, self.state.on_alarm),
            self._sub(PassageEvent, topics.PASSAGES, qos.PASSAGES, self.state.on_passage),
            self._sub(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS, self.state.on_diagnostics),
        ]
        self.previews: dict[str, object] = {}
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_timer(1.0, self.discover)
        self.create_timer(1.0, self.publish_diagnostics)
        self.server.start()
        print(f"railvib view: {self.server.url()}", flush=True)
        self.discover()

    def _sub(self, cls, topic, profile, handler):
        type_name = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
        return self.create_subscription(cls, topic, lambda m: handler(to_json(m, type_name)), profile)

    def discover(self):
        """Subscribe to the preview topics that have appeared on the graph."""
        for name, types in self.get_topic_names_and_types():
            if name.startswith(topics.PREVIEW_PREFIX) and name not in self.previews and topics.PREVIEW_TYPE in types:
                self.previews[name] = self._sub(VibrationPreview, name, PREVIEW_QOS, self.state.on_preview)

    def publish_diagnostics(self):
        c = self.state.counts
        st = status("railvib view", OK, f"serving {self.server.url().split('?')[0]} to {len(self.server.clients)} "
                                        f"page(s)", hardware_id=f"{self.p['host']}:{self.server.port}",
                    clients=len(self.server.clients), pushes=self.server.pushes,
                    dropped_clients=self.server.dropped_clients, preview_topics=len(self.previews),
                    metrics=c["metrics"], preview=c["preview"], alarms=c["alarms"], passages=c["passages"],
                    diagnostics=c["diagnostics"], token=bool(self.p["token"]))
        self.pub_diag.publish(diagnostic_array(self, [st]))

    def close(self):
        self.server.stop()


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    argv = argv[:len(argv) - len(ros)]
    spec = NODE_PARAMETERS["view"]
    ap = Parser(prog="railvib view", description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=number(0, 65535, lo_open=False, integer=True), default=None,
                    help=f"TCP port [-] (default {spec['port'][1]}; 0: any free port, printed)")
    ap.add_argument("--host", default=None,
                    help=f"address to listen on (default {spec['host'][1]}: this machine only; 0.0.0.0: the LAN, "
                         "needs --token)")
    ap.add_argument("--token", default=None,
                    help="a secret every request must carry (?token=T or header X-Railvib-Token: T): at least 8 of "
                         "A-Z a-z 0-9 - . _ ~; required with a --host beyond the loopback (default: none)")
    ap.add_argument("--history-s", type=positive_float, default=None,
                    help=f"metrics kept per sensor [s] (default {spec['history_s'][1]:g})")
    ap.add_argument("--waveform-s", type=positive_float, default=None,
                    help=f"decimated waveform kept per sensor [s] (default {spec['waveform_s'][1]:g})")
    args = parse_args(ap, argv)
    if isinstance(args, int):
        return args
    overrides = [Parameter(k, value=v) for k, v in vars(args).items() if v is not None]
    return spin_node(lambda: View(overrides), ["railvib_view", *ros], name="railvib view")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
