"""QoS of every railvib topic (the table in the README mirrors this file)."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Sensor chunks: reliable and deep (1000 chunks = 50 s at 50 ms), transient local, so that a
#: recorder that discovers a sensor topic a moment after its first chunk still gets every chunk.
SENSOR = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: What the comparator subscribes with: the same, but volatile — a restarted comparator starts
#: from the live stream instead of re-judging (and re-alarming) the last 50 s.
SENSOR_LIVE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: Alarms: reliable + transient-local, the last 100 kept for subscribers that join late.
ALARMS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Passages and predicted forces: reliable + transient-local, last 50 kept.
PASSAGES = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
FORCES = PASSAGES
#: Metrics (1 Hz): reliable, volatile.
METRICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: /diagnostics as ROS 2 diagnostic tools publish it: reliable, volatile.
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: /clock for use_sim_time subscribers.
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
