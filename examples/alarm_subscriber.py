#!/usr/bin/env python3
"""A minimal railvib alarm subscriber: prints every VibrationAlarm as one JSON line.

Start from this to connect a maintenance system, an SMS gateway or a dashboard. It needs only
rclpy and railvib_msgs (``./run python examples/alarm_subscriber.py``). The QoS must be reliable
and transient local to receive the alarms raised before it started (the last 100 are kept).
The JSON form is the one msgs_json/railvib_msgs.VibrationAlarm.schema.json describes
(NaN becomes null, times stay {"sec", "nanosec"}).
"""
import json
import math
import sys

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from railvib_msgs.msg import VibrationAlarm

ALARM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def to_dict(msg):
    """Any ROS message as plain JSON types, field by field."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [to_dict(x) for x in msg]
    if isinstance(msg, float):
        return msg if math.isfinite(msg) else None
    if isinstance(msg, bytes):
        return msg[0]
    return msg


def main():
    rclpy.init()
    node = rclpy.create_node("alarm_subscriber")
    node.create_subscription(VibrationAlarm, "/railvib/alarms",
                             lambda m: print(json.dumps(to_dict(m)), flush=True), ALARM_QOS)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
