# Typed configuration and the runtime basics every device layer shares: the
# clock, the error root and the logging setup.
add_library(thermocell_config STATIC
  error.cpp
  clock.cpp
  asio_clock.cpp
  logging.cpp
  yaml_reader.cpp
  load.cpp
  describe.cpp
  cell.cpp
  plan.cpp
  scene.cpp
  camera_file.cpp
  plan_file.cpp
  yaml_writer.cpp
  part_mesh.cpp
  asio_listen.cpp)
thermocell_target_defaults(thermocell_config)
target_link_libraries(thermocell_config
  PUBLIC thermocell_reconstruction thermocell_protocols yaml-cpp spdlog::spdlog Boost::headers Threads::Threads opencv_core)
