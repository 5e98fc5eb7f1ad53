# Two IEPE accelerometers (100 mV/g) on a USB audio / IEPE interface read through PortAudio
# (railvib/acquisition/backends/audio.py): 24-bit at 48 kHz, decimated anti-aliased to 1 kHz for
# the DIN 45669-1 chain. The backend delivers volts (int32 / 2^31 × volts_full_scale: the input
# voltage at digital full scale, from the interface's datasheet), so the calibration takes
# volts_per_count 1 and the sensor's sensitivity in V/g (100 mV/g → 0.1); the chain integrates the
# acceleration to velocity. full_scale_counts is in volts here too (just below full scale).
# A geophone on such an interface: {input: geophone, volts_per_count: 1.0, sensitivity: 28.8}.
device: iepe_interface
chunk_s: 0.05
silence_timeout_s: 2.0
backend: {type: audio, device: "USB Audio", sample_rate_hz: 48000, output_rate_hz: 1000, volts_full_scale: 2.0}
sensors:
  - id: acc_slab
    kind: accelerometer
    location: floor_slab
    axes:
      - {axis: z, channel: ch0, calibration: {input: accelerometer, volts_per_count: 1.0, sensitivity: 0.1, full_scale_counts: 1.99}}
  - id: acc_wall
    kind: accelerometer
    location: top_floor
    vertical_axis: none     # one horizontal accelerometer on the wall
    axes:
      - {axis: x, channel: ch1, calibration: {input: accelerometer, volts_per_count: 1.0, sensitivity: 0.1, full_scale_counts: 1.99}}
