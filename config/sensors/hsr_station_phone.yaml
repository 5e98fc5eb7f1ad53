# Replay of a real smartphone record (shared/data/hsr-station-vibration, CC BY 4.0): a train pass
# at Huzhou Nanxun HSR station, phone on the platform. Linear acceleration in m/s² at ~99.4 Hz with
# uneven time steps: the file backend resamples onto the mean-rate grid and reports the jitter; the
# comparator evaluates PPV and VdB but refuses KB_F (below the 200 Hz DIN 45669-1 needs). The
# integration high-pass is 2 Hz: the phone's MEMS accelerometer drifts below that.
device: phone_platform
chunk_s: 0.25
# The path is relative to this file and points at the shared data beside the repository checkout.
backend: {type: file, path: ../../../shared/data/hsr-station-vibration/events/clean_train_pass_015.npz, pace: realtime}
sensors:
  - id: phone_platform
    kind: accelerometer
    location: floor_slab
    # the phone lay flat: its z axis is vertical, judged against the 20 mm/s floor-slab value (DIN 4150-3);
    # x and y are horizontal and not judged by it
    vertical_axis: z
    axes:
      - {axis: z, channel: az, calibration: {input: acceleration, unit: m/s^2, integration_highpass_hz: 2.0}}
      - {axis: x, channel: ax, calibration: {input: acceleration, unit: m/s^2, integration_highpass_hz: 2.0}}
      - {axis: y, channel: ay, calibration: {input: acceleration, unit: m/s^2, integration_highpass_hz: 2.0}}
