# The predicted vertical wheel/rail contact force of one wheelset at a defect.

# Wheelset name from the vehicle file, e.g. "car1-bogie1-axle1".
string name
# Position in the vehicle, 0 = front wheelset.
uint32 index
# Rail of this history: "both" (the force of each of the wheelset's two wheels, defect on both
# rails), "left" or "right" (the force of that wheel alone).
string rail
# Time the wheelset reaches the defect, relative to the header stamp [s].
float64 impact_time
# Largest contact force in the history [N].
float64 peak_force
# Contact force per sample, compression positive [N].
float32[] force
