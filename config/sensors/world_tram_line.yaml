# The simulated tram line config/worlds/tram_line_seed.yaml as a data-acquisition device: 4.5 Hz
# geophones (shunted to 0.7 damping, 28.8 V/(m/s)) on a 24-bit ADC over +-2.5 V, i.e.
# 2.5 / 2^23 = 2.98e-7 V per count, full scale 8388607 counts (86.8 mm/s). The geophone's
# response is NOT corrected (as most field setups judging 5-100 Hz): below ~8 Hz the readings
# are low, as in the field. The world's channels are <receiver>/<axis>.
device: sim_tram_line
chunk_s: 0.05
backend: {type: sim, world: config/worlds/tram_line_seed.yaml, seed: 1, pace: realtime}
sensors:
  - id: track_edge
    kind: geophone
    location: foundation        # free field: judged with the foundation guideline
    axes:
      - {axis: z, channel: track_edge/z, calibration: &geo {input: geophone, volts_per_count: 2.98023224e-7, sensitivity: 28.8, natural_frequency_hz: 4.5, damping: 0.7, full_scale_counts: 8388607}}
  - id: foundation
    kind: geophone
    location: foundation
    axes:
      - {axis: x, channel: foundation/x, calibration: *geo}
      - {axis: y, channel: foundation/y, calibration: *geo}
      - {axis: z, channel: foundation/z, calibration: *geo}
  - id: top_floor
    kind: geophone
    location: top_floor
    axes:
      - {axis: x, channel: top_floor/x, calibration: *geo}
      - {axis: y, channel: top_floor/y, calibration: *geo}
      - {axis: z, channel: top_floor/z, calibration: *geo}
  - id: far_field
    kind: geophone
    location: foundation
    axes:
      - {axis: z, channel: far_field/z, calibration: *geo}
