# A local rail defect (joint, switch, crossing) as the simulator models it.

# Defect identifier from config/defects/*.yaml, e.g. "joint-km12.345-left".
string id
# Shape: ramp | step_up | step_down | pulse | negative_pulse | rectangular | none.
string type
# Height of the defect [m]; positive = rail head higher than nominal.
float64 height
# Length of the defect along the rail [m].
float64 length
# Position of the defect's start along the track (chainage) [m].
float64 position
# Which rails carry it: both | left | right (empty: both).
string rails
