# A simulated tram line for the sensor driver's `sim` backend (railvib/world). Everything here is
# the TRUTH that the predictor is not told: it must find the defect's effect from the passages it
# measures and the mobility of a (virtual) drop-weight test. Units SI unless the name says otherwise.
name: tram_line_seed
description: T2006 line over a 1 mm step-up joint, receivers 3-15 m from the track (seed 001 table 1 levels)
sample_rate_hz: 1024          # a real monitor's rate (standards notes: 1024-4096 Hz)
start_epoch_s: 1767258000.0   # 2026-01-01 09:00:00 UTC, a weekday morning
truth_log: false              # true: the sim backend writes the ground truth as JSON lines

line:
  track: ballasted            # config/tracks: the track the wheel/rail forces are computed on
  gauge_m: 1.435
  # Seed 001 table 1: "a T2006 tram running on a step-up joint (h = 1 mm)". On both rails (a
  # worn insulated joint pair); `near`/`far` puts it on one rail only.
  defect: {type: step_up, height_mm: 1.0, rails: both, x_m: 0.0}
  # AAR class 5 (a well-kept line; class 6 is the best): a random irregularity on top of the
  # defect, one realisation for the whole world (the same rail every passage).
  irregularity_class: 5

traffic:
  # The seed's vehicle with 0-8 t of passengers (~110 people at 70 kg) on the car bodies: the
  # predictor's nominal (empty) T2006 is not exactly the truth.
  vehicles:
    - {vehicle: t2006, share: 1.0, payload_t: [0.0, 8.0]}
  speed_kmh: [20.0, 60.0]     # seed 001 table 1 spans 20-80 km/h; an urban line runs 20-60
  interval_s: [30.0, 60.0]    # headways short enough for a demo (a real line: 5-10 min)
  first_passage_s: 8.0        # the first tram reaches the defect 8 s after the start

ground:
  # A soft silty-sand layer over stiffer ground, NOT the seed-like site of
  # railvib/prediction/synthetic_site.py (c_s 160 m/s, 22 Hz): c_s = 145 m/s, nu = 0.33 give
  # c_R = 135 m/s (Viktorov) and c_p = 288 m/s; a 2.2 m layer resonates at c_s/4H = 16.5 Hz
  # horizontally and c_p/4H = 33 Hz vertically.
  shear_wave_speed_m_s: 145.0
  poisson_ratio: 0.33
  density_kg_m3: 1900.0
  material_damping_ratio: 0.05     # soil hysteretic damping 2-5 %, the upper end for a loose silty sand
  rayleigh_amplitude: 0.2          # far-field vertical amplitude factor of a point load (Lamb, order of)
  horizontal_ratio: 0.65           # radial/vertical far-field ratio (Rayleigh ellipticity for nu ~ 1/3)
  layer_thickness_m: 2.2
  layer_damping: {vertical: 0.25, horizontal: 0.30}   # radiation into the half-space: broad peaks
  # Rail head -> ground through pads, sleepers and ballast: a low-pass at the lower end of the
  # full-track resonance (physics notes: typically 50-150 Hz), so that the point mobility peaks
  # near the layer's 33 Hz and falls ~35 dB by 150 Hz (seed 001 fig. 4: a peak at 21-23 Hz, good
  # coherence to 90 Hz, i.e. little response above).
  track_filter: {frequency_hz: 50.0, damping: 0.6}
  rail_spread_m: 0.8               # 1/beta of the rail on its support: a load reaches ~5 sleepers
  # A rail-seat load presses on the ground under its sleeper as on a rigid beam on an elastic bed
  # (1; 0: evenly). With 1 the near and far rails' mobilities differ by ~6 dB at 30-60 Hz (the far
  # rail's waves arrive gauge/c_R later and partly cancel): the error of a near-rail drop test
  # applied to both rails' forces.
  footprint_eccentricity: 1.0
  source_half_length_m: 30.0       # rail seats modelled within +-30 m of the defect
  entry_taper_m: 5.0               # loads fade in/out over the last 5 m
  impulse_tail_s: 2.0              # impulse responses kept: the floor mode (16 Hz, 4 %) decays to 3e-4

building:
  # A four-storey masonry building 7 m from the track, its corner 4 m along the track from the joint.
  foundation_corner_hz: 45.0       # kinematic interaction of a ~3 m strip footing: c_R / 3 m
  top_floor:
    vertical: {frequency_hz: 16.0, damping: 0.04}     # timber/concrete floor slab mode
    horizontal: {frequency_hz: 11.0, damping: 0.05}   # storey (wall) mode of the top floor

receivers:
  # y: distance from the track centreline; x: along the track from the defect.
  - {id: track_edge, x_m: 0.0, y_m: 3.0, location: ground, axes: [z]}
  - {id: foundation, x_m: 4.0, y_m: 7.0, location: foundation, axes: [x, y, z]}
  - {id: top_floor, x_m: 4.0, y_m: 7.0, location: top_floor, axes: [x, y, z]}
  - {id: far_field, x_m: 0.0, y_m: 15.0, location: ground, axes: [z]}

noise:
  # Urban daytime ambient: 1e-6 to 1e-5 m/s r.m.s. in 1-50 Hz; a plateau 1.5-12 Hz.
  microtremor: {rms_m_s: 3.0e-6, band_hz: [1.0, 50.0], corners_hz: [1.5, 12.0]}
  # A street behind the building (40 m from the track): a car or lorry every ~40 s, 8-25 Hz,
  # 0.02-0.15 mm/s at 30 m.
  road: {rate_per_hour: 90, peak_m_s: [2.0e-5, 1.5e-4], band_hz: [8.0, 25.0], duration_s: [2.0, 6.0],
         road_y_m: 40.0, reference_distance_m: 30.0}
  self_noise_v_rms: 2.0e-6         # ADC input noise of a 24-bit logger at ~1 kHz

instrument:
  # A 4.5 Hz geophone shunted to 0.7 damping (standards notes: 28.8 V/(m/s); open circuit 0.56)
  # on a 24-bit ADC over +-2.5 V: 2.98e-7 V per count, full scale 86.8 mm/s.
  natural_frequency_hz: 4.5
  damping: 0.7
  sensitivity_v_per_m_s: 28.8
  adc_bits: 24
  full_scale_v: 2.5

drop_test:
  # Seed 001: masses of 12.5-52 kg from up to 1.5 m on an elastomer support, good to 100-150 Hz.
  mass_kg: 50.0
  height_m: 1.0
  pulse_ms: 3.0                    # half-sine; first spectral zero at 500 Hz
  restitution: 0.4
  hits: 10
  interval_s: 4.0
  sample_rate_hz: 2048
  force_noise_n: 100.0             # load cell + amplifier noise, r.m.s.
  force_full_scale_n: 200000.0     # the load cell's range (a normal hit peaks near 160 kN)
  double_hits: 1
  clipped_hits: 1
  rail: near                       # seed 001: the rail head at the defect (far: the other rail)
