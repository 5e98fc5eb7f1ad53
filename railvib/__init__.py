"""railvib core: standards, signal metrics, vehicle/track physics, prediction, bag I/O.

Pure Python (numpy, scipy). Nothing in this package imports rclpy, so it runs
offline, in tests and in notebooks; the ROS 2 nodes in ``nodes/`` are thin
wrappers over it. SI units inside (m, s, N, m/s); mm/s only in names that say so.
"""
__version__ = "0.1.0"
