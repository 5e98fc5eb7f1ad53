"""QoS of every railvib topic (the table in the README mirrors this file)."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _reliable(depth: int, transient_local: bool) -> QoSProfile:
    """Reliable, keep-last ``depth``; transient local keeps that history for late subscribers."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE)


#: Sensor chunks: reliable and deep (1000 chunks = 50 s at 50 ms), transient local, so that a
#: recorder that discovers a sensor topic a moment after its first chunk still gets every chunk.
SENSOR = _reliable(1000, transient_local=True)
#: What the comparator subscribes with: the same, but volatile — a restarted comparator starts
#: from the live stream instead of re-judging (and re-alarming) the last 50 s.
SENSOR_LIVE = _reliable(1000, transient_local=False)
#: Alarms: reliable + transient-local, the last 100 kept for subscribers that join late.
ALARMS = _reliable(100, transient_local=True)
#: Passages and predicted forces: reliable + transient-local, last 50 kept.
PASSAGES = _reliable(50, transient_local=True)
FORCES = PASSAGES
#: DIN 4150-2 period verdicts and interval records: reliable + transient local, so a late
#: subscriber (a recorder, a report) gets the last ones.
ASSESSMENT = _reliable(100, transient_local=True)
INTERVALS = _reliable(50, transient_local=True)
#: The live preview (VibrationPreview, ~20 Hz per sensor): reliable, volatile, depth 10.
PREVIEW = _reliable(10, transient_local=False)
#: Metrics (1 Hz): reliable, volatile.
METRICS = _reliable(50, transient_local=False)
#: /diagnostics as ROS 2 diagnostic tools publish it: reliable, volatile.
DIAGNOSTICS = _reliable(100, transient_local=False)
#: /clock for use_sim_time subscribers.
CLOCK = _reliable(10, transient_local=False)
