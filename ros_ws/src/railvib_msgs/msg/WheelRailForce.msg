# A predicted wheel/rail force history for one passage over one defect.

# stamp = time of the first force sample.
std_msgs/Header header
# Passage this prediction belongs to.
string passage_id
# Vehicle id from config/vehicles, e.g. "t2006".
string vehicle
# Vehicle speed [m/s].
float64 speed
# The defect that was passed.
Defect defect
# Rails the defect is on: "both" (the same defect on both rails; half-vehicle model, one history
# per wheelset standing for each of its two wheels), "left" or "right" (one rail, facing the
# direction of travel; two-rail model, one history per wheel).
string rails
# Sample rate of the force histories [Hz].
float64 sample_rate
# Static load of one wheel on the rail [N].
float64 static_wheel_load
# One history per wheelset, front first; with rails "left"/"right" two per wheelset (its left
# wheel, then its right wheel; ForceHistory.rail says which).
ForceHistory[] wheelsets
# Track parameter set the forces were simulated on (config/tracks, e.g. "ballasted"); empty from
# older publishers (then "ballasted" is assumed).
string track
# Standard uncertainty of the speed the forces were simulated at [m/s] (the passage's estimate from
# its axle impacts); NaN or 0 if the speed is taken as known.
float64 speed_uncertainty
