# Measured and predicted peaks of one sensor axis during one passage.

# Sensor id.
string sensor_id
# Axis name, e.g. "z".
string axis
# Measured peak particle velocity [m/s]; NaN if not measured.
float64 measured_ppv
# Predicted peak particle velocity [m/s]; NaN if not predicted.
float64 predicted_ppv
# Measured KB_Fmax [-]; NaN if not measured.
float64 measured_kb_fmax
# Predicted KB_Fmax [-]; NaN if not predicted.
float64 predicted_kb_fmax
