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
# Measured VdB (1 s r.m.s. re 1 µin/s, FTA) [dB]; NaN if not measured.
float64 measured_vdb
# Predicted VdB [dB]; NaN if not predicted.
float64 predicted_vdb
# Prediction errors, predicted relative to measured: 20 log10(predicted/measured) for PPV and
# KB_Fmax, the difference of the levels for VdB [dB]; NaN where either side is missing.
float64 ppv_error_db
float64 kb_fmax_error_db
float64 vdb_error_db
