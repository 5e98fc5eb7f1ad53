# Metrics of one sensor over one reporting interval, per axis.

# stamp = end of the interval (sample clock of the sensor).
std_msgs/Header header
# Sensor the metrics belong to.
string sensor_id
# Start of the interval (sample clock).
builtin_interfaces/Time interval_start
# DIN 4150-3 class checked: e.g. "line 2, foundation, short-term".
string din4150_3_class
# DIN 4150-2 class checked: e.g. "residential, day, surface tram".
string din4150_2_class
# One entry per axis, in the sensor's axis order.
AxisMetrics[] axes
# DIN 4150-2 period whose limits are in force: day | night.
string period
# Share of the running assessment period measured so far [-].
float64 period_coverage
# "" or "indicative (fs < 200 Hz)": the KB values come from the indicative chain below 200 Hz.
string kb_note
