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
# The prediction's interval (railvib.prediction.uncertainty): its confidence (e.g. 0.9) and the
# bounds of the predicted PPV [m/s], KB_Fmax [-] and VdB [dB], drawn over every assumed vehicle and
# track value, the Hertz constant, the measured speed's uncertainty and the mobility's random error;
# NaN (and interval_confidence NaN) where there is no interval. interval_largest_source: the input
# that moves the predicted PPV most (e.g. "unsprung mass"); empty without an interval.
float64 interval_confidence
float64 predicted_ppv_low
float64 predicted_ppv_high
float64 predicted_kb_fmax_low
float64 predicted_kb_fmax_high
float64 predicted_vdb_low
float64 predicted_vdb_high
string interval_largest_source
# The measured PPV inside [predicted_ppv_low, predicted_ppv_high] (false without an interval).
bool measured_ppv_inside_interval
# "" or "indicative (fs < 200 Hz)": measured_kb_fmax comes from the indicative chain.
string kb_note
# DIN 45672-2 of the measured passage (DIN 45669-1 working range din45672_2_range: railway 4-315 Hz,
# building 1-80 Hz); false with the reason in din45672_2_note (e.g. a sample rate below 630 Hz).
bool din45672_2_evaluated
string din45672_2_range
string din45672_2_note
# Stretches T1 (about 4 s around the maximum), T2 (the passage), T3 (the event) [s].
float64 t1
float64 t2
float64 t3
# Interval r.m.s. over T1 and T2 [m/s], event value v_E [m/s] and its level L_vE [dB re 5e-8 m/s].
float64 rms_t1
float64 rms_t2
float64 v_e
float64 l_ve
# Third-octave bands 4-315 Hz (nominal centres) [Hz]: level over T1 and maximum of the running
# r.m.s. of each band [dB re 5e-8 m/s].
float32[] third_octave_hz
float32[] third_octave_interval_db
float32[] third_octave_max_db
