format: thermocell-lamp-registers-v1
name: thyristor-setpoint
comment: >
  A thyristor power controller's fieldbus module that takes a power setpoint,
  4096 counts = 100 %; thermocell streams the lock-in sine as setpoints. Check the
  addresses against the device manual before use.
profile: setpoint
word_order: high_first
registers:
  power_setpoint: {address: 0, type: u16, scale: 0.0244140625}
  power_actual: {address: 1, type: u16, scale: 0.0244140625}
  status: {address: 2, type: u16}
  watchdog_ms: {address: 3, type: u16}
status_bits: {on: 0, over_temperature: 1, device_fault: 2}
