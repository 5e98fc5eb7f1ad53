# Replay of a real smartphone record of a train pass (shared/data/hsr-station-vibration): the file
# backend resamples its uneven ~99.4 Hz steps, the comparator evaluates PPV and VdB and an indicative
# KB_F (DIN 45669-1 needs at least 200 Hz: "indicative (fs < 200 Hz)" in every output).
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
    # the sensors file says the phone's z axis is vertical: DIN 4150-3 judges z against the floor-slab
    # value, x and y not; KB_F is indicative below 200 Hz
    params: {line: 2, location: floor_slab, campaign: replay_hsr_phone,
             sensors_files: [../sensors/hsr_station_phone.yaml]}
