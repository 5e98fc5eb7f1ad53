# A passage of a vehicle, detected from the signal or announced.

uint8 ORIGIN_DETECTED=0
uint8 ORIGIN_ANNOUNCED=1

# stamp = start of the passage (sample clock).
std_msgs/Header header
# Unique passage id, e.g. "20261213T103612Z-0007".
string passage_id
# One of ORIGIN_*.
uint8 origin
# Vehicle id from config/vehicles (empty if unknown).
string vehicle
# Vehicle speed [m/s]; NaN if unknown.
float64 speed
# How the speed was obtained: announced | axle_detector | signal | unknown.
string speed_source
# The defect passed (type "none" if not known).
Defect defect
# Start of the passage (sample clock).
builtin_interfaces/Time start
# End of the passage (sample clock).
builtin_interfaces/Time end
# Per sensor axis: measured and predicted PPV and KB_Fmax.
SensorPassageResult[] sensors
