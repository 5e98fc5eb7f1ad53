# A Raspberry Shake 3D on the field network, streaming its UDP data-cast to this laptop.
# Shake counts → V → m/s: the Shake's datasheet gives the overall sensitivity of its 4.5 Hz
# geophones (EHZ/EHN/EHE) as about 3.6e8 counts per m/s; the geophone response is corrected
# down to 1 Hz so that 1–4.5 Hz is measured flat (see railvib/acquisition/calibration.py).
device: shake_rd1
chunk_s: 0.25              # a Shake sends 0.25 s per datagram at 100 Hz
silence_timeout_s: 1.0
backend: {type: udp, port: 8888, sample_rate_hz: 100}
sensors:
  - id: shake_free_field
    kind: geophone
    location: foundation
    axes:
      - axis: z
        channel: EHZ
        calibration: {input: geophone, volts_per_count: 1.0, sensitivity: 3.6e8, natural_frequency_hz: 4.5,
                      damping: 0.56, correct_response: true, corrected_corner_hz: 1.0}
