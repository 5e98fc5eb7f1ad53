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
    # period clock: day (06-22) and night (22-06) limits by the local clock of time_zone; every ended
    # period's DIN 4150-2 verdict on /railvib/assessment; interval records every 60 s on /railvib/intervals;
    # DIN 4150-3 alarm levels 50/80/100 % held for 0.1 s; snapshot bags 10 s before / 20 s after an alarm
    # or a passage onset (bags/field_shake/snapshots/)
    params: {line: 2, location: foundation, area: residential, period: clock, time_zone: Europe/Berlin,
             source: surface_tram, campaign: field_shake, sensors_files: [../sensors/example_udp_shake.yaml],
             interval_s: 60.0, alarm_levels: "0.5,0.8,1.0", alarm_min_duration_s: 0.1,
             snapshot_pre_s: 10.0, snapshot_post_s: 20.0}
  - name: simulator
    node: simulator
    params: {vehicle: t2006, track: ballasted, speed_kmh: 30.0, defect_type: pulse, defect_height_mm: 1.0,
             defect_length_mm: 5.0, defect_id: J12_pulse}
