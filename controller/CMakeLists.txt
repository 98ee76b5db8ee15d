# The daemon: composition root, job storage, operator socket, systemd integration.
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/controller/version.hpp @ONLY)

add_library(thermocell_controller STATIC
  daemon.cpp job_store.cpp job_recorder.cpp systemd_notify.cpp reconstruction_pool.cpp report.cpp verification.cpp cell_runtime.cpp
  cell_controller.cpp operator_socket.cpp instance_lock.cpp mqtt_publisher.cpp web_server.cpp report_html.cpp)
thermocell_target_defaults(thermocell_controller)
target_include_directories(thermocell_controller PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/generated)
# The live page's files when the daemon runs from the build tree (web_server.hpp, find_web_assets).
set_source_files_properties(web_server.cpp PROPERTIES COMPILE_DEFINITIONS "THERMOCELL_SOURCE_WEB_DIR=\"${PROJECT_SOURCE_DIR}/web\"")
target_link_libraries(thermocell_controller
  PUBLIC thermocell_sequencer thermocell_sim thermocell_drivers thermocell_config CLI11::CLI11 nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::SYSTEMD PkgConfig::MOSQUITTO)

add_executable(thermocelld thermocelld.cpp)
thermocell_target_defaults(thermocelld)
target_link_libraries(thermocelld PRIVATE thermocell_controller)

# Installed: the daemon and the live page's files beside it (share/thermocell/web).
include(GNUInstallDirs)
install(TARGETS thermocelld RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/thermocell/web)
