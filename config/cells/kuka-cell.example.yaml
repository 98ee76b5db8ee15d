format: thermocell-cell-v1
name: kuka-cell-example
comment: >
  A starting point for a real cell. The addresses are examples from the
  documentation range (192.0.2.0/24, RFC 5737): replace them with the cell's
  network plan before use. thermocell never connects to them in tests.
devices:
  robot:
    mode: hardware
    eki: {role: client, host: 192.0.2.10, port: 54600, connect_timeout_ms: 3000, heartbeat_ms: 1000}
    rsi: {host: 192.0.2.1, port: 49152, cycle_ms: 4, sensor_type: ImFree}
  lamps:
    mode: hardware
    host: 192.0.2.20
    port: 502
    unit_id: 1
    profile: setpoint
    register_map: ../lamps/thyristor-setpoint.yaml
    response_timeout_ms: 200
    watchdog_ms: 1000
    max_on_time_s: 1800
    setpoint_rate_hz: 50
  projectors:
    - name: projector
      mode: hardware
      host: 192.0.2.30
      port: 50000
      dialect: ../projectors/lap-default.yaml
      max_alignment_residual_mm: 0.4
      mark: circle
      mark_size_mm: 2
      # Its pose in part coordinates, from its alignment to the jig, and what it reaches.
      position_mm: [0, -1500, 3200]
      aim_mm: [0, 0, 0]
      field_of_view_deg: 60
      min_range_mm: 1000
      max_range_mm: 8000
      min_incidence_deg: 15
  camera:
    mode: hardware
    device: 192.0.2.40
    buffer_count: 64
    packet_size_bytes: 8000
    features:
      - {name: IRFormat, value: TemperatureLinear10mK}
  plc:
    mode: hardware
    host: 192.0.2.1
    port: 502
    allowed_clients: [192.0.2.50]
    heartbeat_timeout_ms: 1500
calibration:
  intrinsics: ../calibration/thesis-camera.yaml
  hand_eye: ../calibration/thesis-hand-eye.yaml
# The plant's MQTT broker: the cell's state (retained) and each job's result
# (README "Results to the plant").
plant:
  mqtt:
    host: 192.0.2.50
    port: 1883
# The read-only live page is off unless set; to serve it on the cell network:
# web:
#   listen: 192.0.2.10:8080
storage:
  jobs_root: /var/lib/thermocell/jobs
  min_free_gb: 20
logging:
  level: info
  file: /var/log/thermocell/thermocelld.log
realtime:
  policy: enforce
  rsi_priority: 80
  rsi_cpu: 1
  lock_memory: true
clock:
  kind: steady
plans:
  - {number: 1, file: ../plans/demo.yaml}
