format: thermocell-cell-v1
name: demo-cell
comment: >
  Every device simulated on loopback, with the same drivers and wire protocols as
  the real cell, and a clock running 50 times faster than real time so that the
  plan's real lock-in periods pass in seconds.
devices:
  robot:
    mode: simulated
    eki: {role: client, host: 127.0.0.1, port: 54600}
    rsi: {host: 127.0.0.1, port: 49152, cycle_ms: 4, sensor_type: ImFree}
  lamps:
    mode: simulated
    host: 127.0.0.1
    port: 15020
    profile: setpoint
    register_map: ../lamps/thyristor-setpoint.yaml
    watchdog_ms: 1000
  projector:
    mode: simulated
    host: 127.0.0.1
    port: 15022
    dialect: ../projectors/lap-default.yaml
  camera:
    mode: simulated
    device: 127.0.0.1
    # Loopback carries 64 KiB datagrams: large packets keep 300 frames/s without loss.
    packet_size_bytes: 8000
  plc:
    mode: simulated
    host: 127.0.0.1
    port: 15021
    allowed_clients: [127.0.0.1]
calibration:
  intrinsics: ../calibration/thesis-camera.yaml
  hand_eye: ../calibration/thesis-hand-eye.yaml
storage:
  jobs_root: ../../var/jobs
logging:
  level: info
realtime:
  policy: best_effort
clock:
  kind: scaled
  scale: 50
plans:
  - {number: 1, file: ../plans/demo.yaml}
simulation:
  scene: ../scenes/demo.yaml
