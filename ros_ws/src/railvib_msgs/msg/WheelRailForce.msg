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
# Sample rate of the force histories [Hz].
float64 sample_rate
# Static load of one wheel on the rail [N].
float64 static_wheel_load
# One history per wheelset, front first.
ForceHistory[] wheelsets
