# PackML state machine and the per-field flow; sees devices only through the
# interfaces at the top of drivers/.
add_library(thermocell_sequencer INTERFACE)
target_include_directories(thermocell_sequencer INTERFACE ${THERMOCELL_ROOT})
target_link_libraries(thermocell_sequencer INTERFACE thermocell_drivers)
