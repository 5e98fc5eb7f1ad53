"""railvib ROS 2 nodes: thin rclpy wrappers over the railvib core (one module per node).

Every railvib process that joins DDS (a node, ``railvib echo``, ``play``, ``view``, ``announce``)
uses the environment's ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and, where it is unset, LOCALHOST — the
default ``railvib up`` and ``railvib run`` use too, so that they all find each other on a laptop.
"""
import os

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
