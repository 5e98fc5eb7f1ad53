"""Publish one random message of every published railvib type; write their JSON form first.

    python tests/helpers/publish_examples.py OUT.json SEED [LINGER_S]

Waits until each topic has a subscriber, publishes, then lingers so that the
reliable transport delivers.
"""
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
import random
import sys
import time

import rclpy

from railvib import topics
from railvib.io.msg_schema import PUBLISHED_TYPES, to_json
from nodes.ros_util import message_class, qos_for
from tests.helpers.random_messages import random_message

TOPIC_OF = {t: topic for topic, t in topics.TOPIC_TYPES.items()}
TOPIC_OF[topics.SENSOR_TYPE] = topics.sensor_topic("geo_1")
TOPIC_OF[topics.PREVIEW_TYPE] = topics.preview_topic("geo_1")


def main(out_path, seed, linger_s=3.0):
    rng = random.Random(seed)
    rclpy.init()
    node = rclpy.create_node("publish_examples")
    msgs, pubs = {}, {}
    for type_name in PUBLISHED_TYPES:
        topic = TOPIC_OF[type_name]
        msgs[topic] = random_message(type_name, rng)
        pubs[topic] = node.create_publisher(message_class(type_name), topic, qos_for(topic))
    with open(out_path, "w") as fh:
        json.dump({topic: {"type": next(t for t, tp in TOPIC_OF.items() if tp == topic),
                           "msg": to_json(m, next(t for t, tp in TOPIC_OF.items() if tp == topic))}
                   for topic, m in msgs.items()}, fh)
    t_end = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs.values()) and time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    for topic, pub in pubs.items():
        pub.publish(msgs[topic])
    t_end = time.monotonic() + linger_s
    while time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]) if len(sys.argv) > 3 else 3.0)
