"""Topic names: the public contract of railvib (see README, "Topics and QoS")."""

SENSOR_PREFIX = "/railvib/sensors/"
PREVIEW_PREFIX = "/railvib/preview/"
FORCES = "/railvib/forces"
METRICS = "/railvib/metrics"
ALARMS = "/railvib/alarms"
PASSAGES = "/railvib/passages"
ASSESSMENT = "/railvib/assessment"   #: DIN 4150-2 verdict of each ended day/night period per sensor
INTERVALS = "/railvib/intervals"     #: interval records: VibrationMetrics every interval_s (not in TOPIC_TYPES,
                                     #: which maps each type to one topic)
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"
ROSOUT = "/rosout"

#: Message type of each fixed topic.
TOPIC_TYPES = {
    FORCES: "railvib_msgs/msg/WheelRailForce",
    METRICS: "railvib_msgs/msg/VibrationMetrics",
    ALARMS: "railvib_msgs/msg/VibrationAlarm",
    PASSAGES: "railvib_msgs/msg/PassageEvent",
    ASSESSMENT: "railvib_msgs/msg/AssessmentPeriod",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    CLOCK: "rosgraph_msgs/msg/Clock",
}
SENSOR_TYPE = "railvib_msgs/msg/VibrationChunk"
PREVIEW_TYPE = "railvib_msgs/msg/VibrationPreview"


def sensor_topic(sensor_id: str) -> str:
    """Topic of one sensor's chunks; sensor ids are [A-Za-z0-9_] so that they are valid ROS names."""
    if not sensor_id or not all(c.isalnum() or c == "_" for c in sensor_id) or sensor_id[0].isdigit():
        raise ValueError(f"sensor id {sensor_id!r}: expected letters, digits and '_' (not starting with a digit)")
    return SENSOR_PREFIX + sensor_id


def preview_topic(sensor_id: str) -> str:
    """Topic of one sensor's decimated preview (VibrationPreview)."""
    return PREVIEW_PREFIX + sensor_topic(sensor_id)[len(SENSOR_PREFIX):]
