# A SYNTHETIC site resembling seed 001 fig. 4 (Brussels tram, site 6, ballasted): transfer
# mobilities from the rail head at the defect peaking at 22 Hz, coherent in 10-90 Hz, 13 dB
# lower at the building foundation (6.9 m) than at the track edge (2.7 m). No field test
# behind it: the mobility comes from railvib.prediction.synthetic_site (a soil-layer mode with
# Rayleigh-wave delay, distance decay and material damping; every input listed there with its
# source or marked assumed). Regenerate with
#   ./run python -c "from railvib.prediction.synthetic_site import write_seed_like_site_mobility as w; w('config/sites/seed001_like_mobility.npz')"
# It is the default site of `railvib study` and of the seed-comparison tests.
site: seed001_like
description: synthetic seed-001-like site (ballasted tram track, receivers at 2.7 to 13 m)
din4150_3_line: 2
defect: {id: step_up_1mm, type: step_up, height_mm: 1.0}
mobility_file: seed001_like_mobility.npz
receivers:
  - {sensor_id: track_edge, axis: z, location: foundation}
  - {sensor_id: sidewalk, axis: z, location: foundation}
  - {sensor_id: foundation, axis: z, location: foundation}
  - {sensor_id: building_13m, axis: z, location: foundation}
