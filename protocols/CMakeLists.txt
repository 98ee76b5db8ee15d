# Pure codecs for each wire format (EKI, RSI, Modbus register maps, projector), no I/O.
# The codecs arrive with the device issues; until then this layer has no sources.
add_library(thermocell_protocols INTERFACE)
target_include_directories(thermocell_protocols INTERFACE ${THERMOCELL_ROOT})
target_link_libraries(thermocell_protocols INTERFACE thermocell_reconstruction)
