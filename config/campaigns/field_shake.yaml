# A field campaign: a Raspberry Shake streaming to this laptop, DIN 4150 monitoring, predicted forces
# for every detected passage, everything recorded.   ./run railvib up config/campaigns/field_shake.yaml
campaign: field_shake
description: free-field Shake beside a tram joint; dwelling of DIN 4150-3 line 2
# DDS stays on this laptop (the Shake streams UDP to it). For a second host, e.g. a monitoring laptop
# at 10.0.0.2: discovery_range: subnet, or keep localhost and add static_peers: [10.0.0.2]
discovery_range: localhost
nodes:
  - name: recorder
    node: recorder
    params: {campaign: field_shake}
  - name: shake_rd1
    node: sensor_driver
    params: {sensors_file: ../sensors/example_udp_shake.yaml}
  - name: comparator
    node: comparator
    params: {line: 2, location: foundation, area: residential, period: day, source: surface_tram,
             campaign: field_shake}
  - name: simulator
    node: simulator
    params: {vehicle: t2006, track: ballasted, speed_kmh: 30.0, defect_type: pulse, defect_height_mm: 1.0,
             defect_length_mm: 5.0, defect_id: J12_pulse}
