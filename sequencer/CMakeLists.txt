# PackML state machine and the per-field flow; sees devices only through the
# interfaces at the top of drivers/.
add_library(thermocell_sequencer STATIC packml_machine.cpp field_runner.cpp field_order.cpp job_event.cpp sequencer.cpp)
thermocell_target_defaults(thermocell_sequencer)
target_link_libraries(thermocell_sequencer PUBLIC thermocell_drivers)
