# A SYNTHETIC example line for `railvib repair`: three defects of a tram line, their sites (site
# files under config/sites, synthetic seed-001-like mobilities) and one repair option each.
# Traffic: T2006 trams every 7.5 min by day (06-22: 128 passages over each defect), a thinner
# service at night (22-06: 24). The passages of a vehicle are shared equally among its speeds.
#   ./run railvib repair config/lines/example_line.yaml [--json] [--out DIR]
line: tram_line_4_example
description: synthetic tram line with a raised joint, a weld step-up (inverted estimate) and the seed-001-like step
track: ballasted
din4150_2: {area: residential, source: surface_tram}
din4150_3: {duration: short_term}
traffic:
  day:      # 06-22
    - {vehicle: t2006, passages: 128, speeds_kmh: [20, 30, 40]}
  night:    # 22-06
    - {vehicle: t2006, passages: 24, speed_range_kmh: [30, 50], speed_classes: 3}
repairs:
  replace_joint: {label: replace joint, residual_mm: 0}
  grind: {label: grind, residual_mm: 0.2}
sites:
  - {file: ../sites/line4_j12_joint.yaml, repair: replace_joint}
  - file: ../sites/line4_w7_weld.yaml
    repair: grind
    # the height from the passages (railvib.prediction.inversion.invert_height, HeightEstimate.as_dict):
    # replaces the site file's straightedge value; the ends of its 95 % interval are simulated too
    estimate: {type: step_up, height_mm: 1.6, height_mm_low: 1.3, height_mm_high: 2.0}
  - {file: seed001_like, repair: grind}
