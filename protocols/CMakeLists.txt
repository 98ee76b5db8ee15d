# Pure codecs for each wire format (EKI, RSI, Modbus register maps, projector), no I/O.
add_library(thermocell_protocols STATIC
  modbus.cpp lamp_registers.cpp plc_registers.cpp kuka_rsi.cpp kuka_eki.cpp projector_dialect.cpp)
thermocell_target_defaults(thermocell_protocols)
target_link_libraries(thermocell_protocols PUBLIC thermocell_core thermocell_reconstruction PRIVATE pugixml::pugixml)
