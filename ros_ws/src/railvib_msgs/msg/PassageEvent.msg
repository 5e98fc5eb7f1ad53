# A passage of a vehicle, detected from the signal or announced.

uint8 ORIGIN_DETECTED=0
uint8 ORIGIN_ANNOUNCED=1

# stamp = start of the passage (sample clock).
std_msgs/Header header
# Unique passage id, e.g. "20261213T103612Z-0007".
string passage_id
# One of ORIGIN_*.
uint8 origin
# How the speed was obtained (speed_method).
string SPEED_AXLE_SPACING="axle_spacing"
string SPEED_ANNOUNCED="announced"
string SPEED_NOMINAL="nominal"
string SPEED_UNKNOWN="unknown"

# Vehicle id from config/vehicles; empty if unknown or if no vehicle of the library matched the
# measured axle-impact train (speed_note then says "no vehicle matched").
string vehicle
# How well the measured axle-impact train matches that vehicle's axle layout: the correlation of
# the impact envelope with the layout's impact train [-], 0..1; NaN if not evaluated.
float64 vehicle_score
# Vehicle speed [m/s]; NaN if unknown. With speed_method "nominal" it is only a fallback: the
# configured nominal speed of the line (NaN if none is configured: use your own).
float64 speed
# Standard uncertainty of speed [m/s]; NaN unless measured (speed_method "axle_spacing").
float64 speed_uncertainty
# One of SPEED_*: axle_spacing (from the axle-impact times of the detected passage), announced,
# nominal (no estimate: the fallback, see speed_note), unknown.
string speed_method
# Why there is no estimate (e.g. "no vehicle matched (...)", "too few impacts (1) ..."); empty otherwise.
string speed_note
# Deprecated: the value of speed_method, for older readers (announced | axle_spacing | nominal | unknown).
string speed_source
# The defect passed (type "none" if not known).
Defect defect
# Start of the passage (sample clock).
builtin_interfaces/Time start
# End of the passage (sample clock).
builtin_interfaces/Time end
# Per sensor axis: measured and predicted PPV and KB_Fmax.
SensorPassageResult[] sensors
