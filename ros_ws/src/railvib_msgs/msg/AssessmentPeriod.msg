# DIN 4150-2 over one assessment period of one sensor: day 06-22 (T_r = 16 h) or night 22-06
# (T_r = 8 h) of the local clock (the comparator's time_zone). Published when the period ends
# (complete true) on /railvib/assessment, transient local, so a late subscriber gets the last ones.

# stamp = end of the period (UTC); frame_id = sensor id.
std_msgs/Header header
string sensor_id
# day | night, and the local date the period starts on (ISO, e.g. 2026-12-15).
string period
string date
builtin_interfaces/Time start
builtin_interfaces/Time end
# True when the period has ended; false for the running period so far.
bool complete
# Measured 30 s cycles / cycles of T_r [-] (unmeasured cycles count as quiet).
float64 coverage
# Class judged, e.g. "residential, night, surface tram (DIN 4150-2:1999)".
string din4150_2_class
# Table 1 values in force (rail rules applied) [-].
float64 a_u
float64 a_o
float64 a_r
# "met" | "not met" | "undetermined" over every axis.
string overall
# "" or "indicative (fs < 200 Hz)".
string kb_note
# Per axis, in the same order.
string[] axes
float64[] kb_fmax
float64[] kb_ftm
float64[] kb_ftr
string[] verdict
string[] reason
bool[] investigate
