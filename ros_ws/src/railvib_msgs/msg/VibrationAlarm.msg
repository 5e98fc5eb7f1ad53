# An exceedance of a DIN 4150 limit (or its warning fraction), or its end.

uint8 SEVERITY_INFO=0
uint8 SEVERITY_WARNING=1
uint8 SEVERITY_ALARM=2
uint8 SEVERITY_CLEAR=3

uint8 SOURCE_MEASURED=0
uint8 SOURCE_PREDICTED=1

# stamp = time of the sample that started (or, for CLEAR, ended) the episode.
std_msgs/Header header
# One of SEVERITY_*.
uint8 severity
# One of SOURCE_*.
uint8 source
# Episode counter; the CLEAR of an episode carries the id of its alarm.
uint64 episode_id
# Standard, e.g. "DIN 4150-3" or "DIN 4150-2".
string standard
# Clause or class, e.g. "line 2, foundation, short-term".
string clause
# Sensor that exceeded.
string sensor_id
# Axis that exceeded, e.g. "z".
string axis
# Quantity compared: ppv | kb_fmax | kb_ftr.
string quantity
# Value compared, in SI: m/s for ppv, dimensionless for KB.
float64 value
# Limit it was compared with (already scaled by the warning fraction for WARNING), SI as value.
float64 limit
# Dominant frequency at the exceedance [Hz].
float64 frequency
# Passage during which it happened (empty if none known).
string passage_id
# One sentence a person can read, with values in the standard's units.
string text
# The alarm level crossed, as a fraction of the limit (e.g. 0.5, 0.8, 1.0 of the DIN 4150-3
# guideline value; the levels are per sensor, see the comparator's alarm_levels) [-]; for a CLEAR
# the highest level the episode reached.
float64 level
# A PREDICTED alarm with the prediction's interval: where in it the limit is exceeded, "low" (even
# its low end: ALARM), "centre" (the central value: ALARM) or "high" (only its high end: WARNING);
# empty for a measured alarm or a prediction without an interval.
string exceeded_at
