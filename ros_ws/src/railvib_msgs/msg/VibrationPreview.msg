# Decimated picture of one sensor for plots (Foxglove, the live view): one message per sensor and
# preview interval (about 20 Hz, never above 60 Hz), published beside the full-rate chunks.

# stamp = end of the preview interval (sample clock of the sensor); frame_id = location id.
std_msgs/Header header
# Sensor the preview belongs to; the topic is /railvib/preview/<sensor_id>.
string sensor_id
# Axis names, in the order of the arrays below.
string[] axes
# Length of the preview interval [s].
float64 interval_s
# Largest |v| of each axis over the interval [m/s].
float32[] peak_m_s
# Velocity of each axis at the end of the interval [m/s] (a decimated waveform).
float32[] v_m_s
# KB_F of each axis at the end of the interval (NaN where KB is not evaluated) [-].
float32[] kb_f
