# Simulators of every device, speaking the real wire protocols on loopback, and
# the thermal scene renderer, and the grading of found defects against the scene.
add_library(thermocell_sim STATIC
  lamps/lamp_simulator.cpp
  plc/plc_simulator.cpp
  robot/robot_simulator.cpp
  scene/lateral_heat_flow.cpp
  scene/scene_geometry.cpp
  scene/thermal_scene.cpp
  scene/simulated_camera.cpp
  projector/projector_simulator.cpp
  truth/defect_match.cpp
  truth/grader.cpp
  pod/pod_study.cpp
  pod/pod_plots.cpp)
thermocell_target_defaults(thermocell_sim)
target_link_libraries(thermocell_sim
  PUBLIC thermocell_config thermocell_protocols thermocell_reconstruction nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::MODBUS PkgConfig::ARAVIS Threads::Threads)
