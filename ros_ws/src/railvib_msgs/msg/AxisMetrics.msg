# Vibration metrics of one sensor axis and the limits they were checked against.

# Axis name, e.g. "z".
string axis
# KB_F(t) at the end of the interval (DIN 4150-2, tau = 0.125 s) [-].
float64 kb_f
# Largest KB_F in the interval [-].
float64 kb_fmax
# KB_FTm over the complete 30 s cycles since the start of the record [-].
float64 kb_ftm
# Peak particle velocity |v| in the interval [m/s].
float64 ppv
# Dominant frequency at the peak [Hz].
float64 dominant_frequency
# How dominant_frequency was found: zero_crossings | spectrum.
string frequency_method
# Largest FTA velocity level (1 s r.m.s. re 1 micro-inch/s) since the record started [VdB].
float64 vdb_max
# DIN 4150-3 guideline value at dominant_frequency [m/s].
float64 ppv_limit
# DIN 4150-2 Table 1 lower value A_u in force (rail rules applied) [-].
float64 a_u
# DIN 4150-2 Table 1 upper value A_o in force (not a criterion for rail traffic) [-].
float64 a_o
# DIN 4150-2 Table 1 value A_r for KB_FTr in force (rail rules applied) [-].
float64 a_r
# Passages of this axis compared with their prediction so far, and the running mean and standard
# deviation of the PPV error 20 log10(predicted/measured) [dB] (NaN until there are some).
uint32 compared_passages
float64 ppv_error_db_mean
float64 ppv_error_db_std
# Passages of this axis predicted with an interval so far, and the share of them whose measured PPV
# was inside it [-] (NaN until there is one): a live check that the intervals are honest (about
# the interval's confidence, e.g. 0.9, when they are).
uint32 interval_passages
float64 ppv_interval_coverage
# Largest FTA velocity level (1 s r.m.s. re 1 micro-inch/s) of the windows ending in this interval [VdB].
float64 vdb
# Why DIN 4150-3 does not judge this axis at the sensor's location (e.g. the vertical axis on the
# top floor); empty when it does (ppv_limit is then NaN otherwise).
string din4150_3_note
# DIN 4150-2 over the running assessment period (day 06-22 / night 22-06 local time) so far:
# KB_Fmax, KB_FTr (with T_r of the whole period) and the verdict so far (empty before the first cycle).
float64 period_kb_fmax
float64 period_kb_ftr
string period_verdict
