# Simulators of every device, speaking the real wire protocols on loopback, and
# the thermal scene renderer. They arrive with the device issues.
add_library(thermocell_sim INTERFACE)
target_include_directories(thermocell_sim INTERFACE ${THERMOCELL_ROOT})
target_link_libraries(thermocell_sim INTERFACE thermocell_config thermocell_protocols thermocell_reconstruction)
