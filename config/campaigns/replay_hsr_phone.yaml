# Replay of a real smartphone record of a train pass (shared/data/hsr-station-vibration): the file
# backend resamples its uneven ~99.4 Hz steps, the comparator evaluates PPV and VdB and reports on
# /diagnostics that KB_F (DIN 45669-1 needs at least 200 Hz) cannot be evaluated.
#   ./run railvib up config/campaigns/replay_hsr_phone.yaml --duration 20
campaign: replay_hsr_phone
nodes:
  - name: recorder
    node: recorder
    params: {campaign: replay_hsr_phone}
  - name: phone
    node: sensor_driver
    params: {sensors_file: ../sensors/hsr_station_phone.yaml}
  - name: comparator
    node: comparator
    params: {line: 2, location: floor_slab, campaign: replay_hsr_phone}
