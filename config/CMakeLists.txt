# Typed configuration: the cell, plan and scene files, parsed and checked.
add_library(thermocell_config STATIC
  yaml_reader.cpp
  load.cpp
  describe.cpp
  key_table.cpp
  keys.cpp
  cell.cpp
  plan.cpp
  pod_capability.cpp
  standard.cpp
  scene.cpp
  camera_file.cpp
  plan_file.cpp
  yaml_writer.cpp
  part_mesh.cpp
  reach_check.cpp)
thermocell_target_defaults(thermocell_config)
target_link_libraries(thermocell_config
  PUBLIC thermocell_core thermocell_reconstruction thermocell_protocols yaml-cpp opencv_core)
