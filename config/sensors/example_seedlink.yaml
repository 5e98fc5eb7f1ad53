# A triaxial 4.5 Hz geophone on a seismic digitizer that serves SeedLink (ringserver, SeisComP,
# a Güralp/Nanometrics/REF TEK unit, a Raspberry Shake server), 250 Hz (railvib/acquisition/backends/seedlink.py).
# Every axis names its stream NET.STA.LOC.CHA. Counts → m/s here from the datasheets: a 24-bit
# ±2.5 V digitizer (2.98e-7 V/count) and a 28.8 V/(m/s) element. With the digitizer's StationXML
# instead, give backend.response_file (and calibration {input: velocity, unit: m/s}): the counts
# are then divided by each channel's overall sensitivity as the StationXML states it (optionally
# recalculated at response_frequency_hz).
device: digitizer1
chunk_s: 0.05
silence_timeout_s: 5.0        # a SeedLink record of 512 bytes holds 1-2 s of data
backend: {type: seedlink, host: 127.0.0.1, port: 18000, network_timeout_s: 10, max_backoff_s: 30}
sensors:
  - id: geo_foundation
    kind: geophone
    location: foundation
    axes:
      - {axis: z, channel: XX.SITE1.00.HHZ, calibration: {input: geophone, volts_per_count: 2.98e-7, sensitivity: 28.8, full_scale_counts: 8388607}}
      - {axis: x, channel: XX.SITE1.00.HHE, calibration: {input: geophone, volts_per_count: 2.98e-7, sensitivity: 28.8, full_scale_counts: 8388607}}
      - {axis: y, channel: XX.SITE1.00.HHN, calibration: {input: geophone, volts_per_count: 2.98e-7, sensitivity: 28.8, full_scale_counts: 8388607}}
