# Device interfaces (top-level headers, what the sequencer sees) and, in the
# subfolders, the drivers doing I/O: kuka/, lamps/, projector/, camera/, plc/.
add_library(thermocell_drivers STATIC
  device.cpp
  link/tcp_link.cpp
  camera/aravis_camera.cpp
  projector/lap_projector.cpp
  projector/projector_bank.cpp
  kuka/kuka_robot.cpp
  kuka/rsi_server.cpp
  lamps/modbus_lamps.cpp
  plc/modbus_plc_server.cpp)
thermocell_target_defaults(thermocell_drivers)
target_link_libraries(thermocell_drivers
  PUBLIC thermocell_config thermocell_protocols thermocell_reconstruction
  PRIVATE PkgConfig::MODBUS PkgConfig::ARAVIS Threads::Threads)
