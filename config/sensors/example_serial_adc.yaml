# A 3-axis 4.5 Hz geophone on a 24-bit USB ADC speaking railvib's serial line protocol
# (railvib/acquisition/backends/serial_line.py). 24-bit, ±2.5 V: 2.98e-7 V/count; geophone
# 28.8 V/(m/s) (datasheet of a typical SM-24 type element).
device: usb_adc1
chunk_s: 0.05
backend: {type: serial, port: /dev/ttyACM0, baud: 921600}
sensors:
  - id: geo_foundation
    kind: geophone
    location: foundation
    axes:
      - {axis: z, channel: ch0, calibration: {input: geophone, volts_per_count: 2.98e-7, sensitivity: 28.8, full_scale_counts: 8388607}}
      - {axis: x, channel: ch1, calibration: {input: geophone, volts_per_count: 2.98e-7, sensitivity: 28.8, full_scale_counts: 8388607}}
      - {axis: y, channel: ch2, calibration: {input: geophone, volts_per_count: 2.98e-7, sensitivity: 28.8, full_scale_counts: 8388607}}
