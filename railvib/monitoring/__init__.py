"""Live monitoring (no ROS): streaming metrics per sensor, DIN 4150 alarm episodes with
hysteresis, passage detection. ``nodes/comparator.py`` is the thin ROS wrapper."""
