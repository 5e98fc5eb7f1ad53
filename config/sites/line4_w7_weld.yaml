# A SYNTHETIC site of the example tram line (config/lines/example_line.yaml): a step-up at a
# thermite weld W7 (1.5 mm by straightedge) in front of a dwelling (DIN 4150-3 line 2), front
# foundation 4 m and rear foundation 9 m from the track. No field test behind it: the mobility
# is the seed-001-like one of railvib.prediction.synthetic_site at those distances. Regenerate with
#   ./run python -c "from railvib.prediction.synthetic_site import seed_like_site_mobility as m; m({'house_front/z': 4.0, 'house_rear/z': 9.0}).save('config/sites/line4_w7_weld_mobility.npz')"
site: line4_w7_weld
description: synthetic weld step-up W7 in front of a dwelling (receivers 4 m and 9 m)
din4150_3_line: 2
defect: {id: W7, type: step_up, height_mm: 1.5}
mobility_file: line4_w7_weld_mobility.npz
receivers:
  - {sensor_id: house_front, axis: z, location: foundation}
  - {sensor_id: house_rear, axis: z, location: foundation}
