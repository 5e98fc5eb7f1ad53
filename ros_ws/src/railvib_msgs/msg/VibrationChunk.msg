# A block of consecutive samples from one sensor, all axes, one sample clock.

uint8 KIND_GEOPHONE=0
uint8 KIND_ACCELEROMETER=1
uint8 KIND_FORCE=2

# Bits of `flags`.
# Samples were lost before this chunk (see gap_samples).
uint16 FLAG_GAP=1
# At least one sample reached the digitiser's full scale.
uint16 FLAG_CLIPPED=2
# At least one sample is NaN or Inf; consumers exclude the chunk from metrics.
uint16 FLAG_INVALID=4
# The sample rate differs from the previous chunk of this sensor.
uint16 FLAG_RATE_CHANGE=8

# stamp = time of the first sample, from the sample clock (not arrival time);
# frame_id = the sensor's location id.
std_msgs/Header header
# Sensor identifier; the topic is /railvib/sensors/<sensor_id>.
string sensor_id
# One of KIND_*.
uint8 kind
# Physical quantity of the samples: velocity | acceleration | force.
string quantity
# SI unit of the samples: m/s | m/s^2 | N.
string unit
# Axis names in the order of the sample blocks, e.g. "z", or "x", "y", "z".
string[] axes
# Sample rate [Hz].
float64 sample_rate
# Chunk counter of this sensor within one driver run, +1 per chunk; a jump means chunks were lost
# in transport. It starts at 0 again when run_id changes.
uint64 sequence
# Identifier of the driver run that produced the chunk: random and non-zero, fixed for the life of
# one sensor_driver process (0: unknown, e.g. a bag recorded before run_id existed). A new value is a
# restart; the chunks lost while the driver was down follow from the sample clock (the gap between
# the last chunk of the old run and the first of the new one).
uint64 run_id
# Number of samples per axis in this chunk.
uint32 samples_per_axis
# Samples, axis-major: samples[a * samples_per_axis + i] is sample i of axis a [unit].
float32[] samples
# Bitmask of FLAG_*.
uint16 flags
# Number of samples per axis missing immediately before this chunk (with FLAG_GAP).
uint32 gap_samples
