format: thermocell-lamp-registers-v1
name: sine-generator
comment: >
  A lamp controller with a built-in sine generator: frequency in micro-hertz
  (32 bit), amplitude and offset in 0.01 %, run starts the sine at zero phase,
  and a maximum on-time in seconds after which the controller switches off.
  Check the addresses against the device manual before use.
profile: generator
word_order: high_first
registers:
  power_setpoint: {address: 0, type: u16, scale: 0.01}
  power_actual: {address: 1, type: u16, scale: 0.01}
  status: {address: 2, type: u16}
  watchdog_ms: {address: 3, type: u16}
  frequency_hz: {address: 10, type: u32, scale: 0.000001}
  amplitude_pct: {address: 12, type: u16, scale: 0.01}
  offset_pct: {address: 13, type: u16, scale: 0.01}
  run: {address: 14, type: u16}
  # The controller's own limit on continuous power (s); thermocell writes
  # devices.lamps.max_on_time_s into it at activation.
  max_on_time_s: {address: 15, type: u16}
status_bits: {on: 0, over_temperature: 1, device_fault: 2}
