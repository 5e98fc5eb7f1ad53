# A SYNTHETIC site of the example tram line (config/lines/example_line.yaml): a raised insulated
# joint (proud rail end, 2 mm × 6 mm) in front of a listed building (DIN 4150-3 line 3), front
# foundation 3.5 m and rear foundation 8 m from the track. No field test behind it: the mobility
# is the seed-001-like one of railvib.prediction.synthetic_site at those distances. Regenerate with
#   ./run python -c "from railvib.prediction.synthetic_site import seed_like_site_mobility as m; m({'listed_front/z': 3.5, 'listed_rear/z': 8.0}).save('config/sites/line4_j12_joint_mobility.npz')"
site: line4_j12_joint
description: synthetic raised joint J12 in front of a listed building (receivers 3.5 m and 8 m)
din4150_3_line: 3
defect: {id: J12, type: pulse, height_mm: 2.0, length_mm: 6.0}
mobility_file: line4_j12_joint_mobility.npz
receivers:
  - {sensor_id: listed_front, axis: z, location: foundation}
  - {sensor_id: listed_rear, axis: z, location: foundation}
