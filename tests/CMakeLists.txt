list(APPEND CMAKE_MODULE_PATH ${Catch2_DIR})
include(Catch)

add_library(thermocell_test_support STATIC support/catch_main.cpp support/temp_dir.cpp)
thermocell_target_defaults(thermocell_test_support)
target_link_libraries(thermocell_test_support PUBLIC Catch2::Catch2)
target_compile_definitions(thermocell_test_support PUBLIC THERMOCELL_SOURCE_DIR="${THERMOCELL_ROOT}")

# One executable per layer under test; ctest sees every Catch2 test case.
# SERIAL: the tests time real network peers (phase reference within 1 ms,
# watchdogs), so they do not share the two cores with other tests. A test that
# cannot run here (a tmpfs needs root) prints THERMOCELL-SKIP: and ctest reports
# it skipped.
# TIMEOUT: seconds a test case may take (120 unless given), times
# THERMOCELL_TEST_TIMEOUT_SCALE. A timeout catches a hang, it measures no speed:
# the sanitizer presets scale it, as their builds run the numerical tests (Eigen's
# sparse LU in the finite-volume reference) ten times slower than the release build.
set(THERMOCELL_TEST_TIMEOUT_SCALE 1 CACHE STRING "factor on every test's timeout")
function(thermocell_test name)
  cmake_parse_arguments(ARG "SERIAL" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()
  math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${THERMOCELL_TEST_TIMEOUT_SCALE}")
  add_executable(${name} ${ARG_SOURCES})
  thermocell_target_defaults(${name})
  target_link_libraries(${name} PRIVATE thermocell_test_support ${ARG_LIBS})
  if(ARG_SERIAL)
    catch_discover_tests(${name} TEST_PREFIX "${name}: " PROPERTIES TIMEOUT ${ARG_TIMEOUT} RUN_SERIAL TRUE
      SKIP_REGULAR_EXPRESSION "THERMOCELL-SKIP:")
  else()
    catch_discover_tests(${name} TEST_PREFIX "${name}: " PROPERTIES TIMEOUT ${ARG_TIMEOUT}
      SKIP_REGULAR_EXPRESSION "THERMOCELL-SKIP:")
  endif()
endfunction()

thermocell_test(reconstruction_tests
  SOURCES
    unit/rigid_test.cpp unit/frames_test.cpp unit/thermal_test.cpp unit/camera_test.cpp
    unit/pnp_test.cpp unit/handeye_test.cpp unit/intrinsic_calibration_test.cpp
    unit/lockin_test.cpp unit/spots_test.cpp unit/mesh_test.cpp unit/texture_test.cpp unit/plan_generator_test.cpp
    unit/pose_selection_test.cpp unit/frame_files_test.cpp unit/overlay_test.cpp
    unit/projector_reach_test.cpp unit/pipeline_test.cpp unit/pod_analysis_test.cpp
  LIBS thermocell_reconstruction)
thermocell_test(config_tests
  SOURCES unit/config_test.cpp unit/key_table_test.cpp unit/clock_test.cpp unit/logging_test.cpp unit/backoff_test.cpp
    unit/acceptor_test.cpp
  LIBS thermocell_config)
thermocell_test(protocols_tests
  SOURCES unit/modbus_test.cpp unit/kuka_rsi_test.cpp unit/kuka_eki_test.cpp unit/krc_package_test.cpp
    unit/projector_dialect_test.cpp unit/codec_robustness_test.cpp
  LIBS thermocell_protocols pugixml::pugixml)
thermocell_test(drivers_tests
  SOURCES unit/device_test.cpp
  LIBS thermocell_drivers)
thermocell_test(sequencer_tests
  SOURCES unit/packml_machine_test.cpp unit/field_runner_test.cpp unit/field_table_test.cpp unit/field_order_test.cpp unit/sequencer_test.cpp
    unit/sequencer_safety_test.cpp
  LIBS thermocell_sequencer thermocell_sim thermocell_config)
# Writes that fail on request (support/failing_writes.hpp): shared, so that its
# write() and fsync() come before the C library's for the whole test process.
add_library(thermocell_failing_writes SHARED support/failing_writes.cpp)
thermocell_target_defaults(thermocell_failing_writes)
target_link_libraries(thermocell_failing_writes PRIVATE ${CMAKE_DL_LIBS})

# SERIAL: the daemon tests run the demo cell, whose simulators bind its fixed ports.
thermocell_test(controller_tests SERIAL
  SOURCES unit/job_store_test.cpp unit/verification_test.cpp integration/job_run_test.cpp integration/systemd_notify_test.cpp
    integration/operator_socket_test.cpp integration/mqtt_test.cpp integration/web_server_test.cpp
  LIBS thermocell_failing_writes thermocell_controller thermocell_reconstruction PkgConfig::MOSQUITTO)
target_compile_definitions(controller_tests PRIVATE THERMOCELL_DAEMON_BINARY="$<TARGET_FILE:thermocelld>")
add_dependencies(controller_tests thermocelld)

add_test(NAME "layers: no lower folder includes a higher one"
  COMMAND bash ${THERMOCELL_ROOT}/tests/integration/layers_test.sh ${THERMOCELL_ROOT})
add_test(NAME "daemon: check-config, errors, version, signals"
  COMMAND bash ${THERMOCELL_ROOT}/tests/integration/daemon_test.sh $<TARGET_FILE:thermocelld> ${THERMOCELL_ROOT}
    $<TARGET_FILE:thermocellctl>)
math(EXPR daemon_timeout "60 * ${THERMOCELL_TEST_TIMEOUT_SCALE}")
set_tests_properties("daemon: check-config, errors, version, signals" PROPERTIES TIMEOUT ${daemon_timeout} RUN_SERIAL TRUE)

thermocell_test(cli_tests
  SOURCES integration/recon_cli_test.cpp integration/plan_cli_test.cpp
  LIBS thermocell_reconstruction thermocell_config opencv_imgcodecs nlohmann_json::nlohmann_json)
target_compile_definitions(cli_tests PRIVATE
  THERMOCELL_RECON_BINARY="$<TARGET_FILE:thermocell-recon>"
  THERMOCELL_CALIB_BINARY="$<TARGET_FILE:thermocell-calib>"
  THERMOCELL_PLAN_BINARY="$<TARGET_FILE:thermocell-plan>")
add_dependencies(cli_tests thermocell-recon thermocell-calib thermocell-plan)

# thermocell-bench is built with THERMOCELL_BENCHMARKS (not in the sanitizer builds).
# Its RSI server against the test's robot-side peer: the README's way to measure a
# real KRC must keep working. SERIAL: the peer sends on a 4 ms cycle.
if(THERMOCELL_BENCHMARKS)
  thermocell_test(bench_cli_tests SERIAL
    SOURCES integration/rsi_bench_cli_test.cpp
    LIBS thermocell_protocols nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_cli_tests PRIVATE THERMOCELL_BENCH_BINARY="$<TARGET_FILE:thermocell-bench>")
  add_dependencies(bench_cli_tests thermocell-bench)
endif()

thermocell_test(sim_tests SERIAL
  SOURCES integration/lamp_simulator_test.cpp unit/robot_simulation_test.cpp unit/thermal_scene_test.cpp unit/lateral_heat_flow_test.cpp
    unit/defect_match_test.cpp unit/grader_test.cpp unit/pod_study_test.cpp
  LIBS thermocell_sim thermocell_config thermocell_reconstruction PkgConfig::MODBUS)

# The shipped POD study of the demo plan, refitted by code that shares nothing with
# reconstruction/pod: the same a90 and a90/95 within 5 %.
add_test(NAME "POD: the demo plan's study refitted independently gives its a90 and a90/95 within 5 %"
  COMMAND ${THERMOCELL_ROOT}/tools/pod-refit ${THERMOCELL_ROOT}/config/pod/demo --tolerance 0.05)

add_test(NAME "test names: no character that breaks ctest discovery"
  COMMAND bash ${THERMOCELL_ROOT}/tests/integration/test_names_test.sh ${THERMOCELL_ROOT})

thermocell_test(drivers_integration_tests SERIAL
  SOURCES integration/lamps_driver_test.cpp integration/plc_server_test.cpp integration/robot_link_test.cpp
    integration/tcp_link_test.cpp
  LIBS thermocell_drivers thermocell_sim thermocell_config PkgConfig::MODBUS)
target_compile_definitions(drivers_integration_tests PRIVATE THERMOCELL_SIM_BINARY="$<TARGET_FILE:thermocell-sim>")
add_dependencies(drivers_integration_tests thermocell-sim)

# The camera, the projector and the scene they serve. GigE Vision on loopback:
# GVCP's port 3956 is fixed, so one camera test at a time.
thermocell_test(camera_tests SERIAL
  SOURCES integration/camera_test.cpp integration/projector_test.cpp
  LIBS thermocell_drivers thermocell_sim thermocell_config)

# End to end: thermocelld with a small cell, every device simulated on loopback
# (fixed ports and the GVCP port: alone).
# 300 s: a fault matrix runs several jobs, and a sanitizer build runs them slower.
thermocell_test(e2e_tests SERIAL TIMEOUT 300
  SOURCES e2e/dry_run_test.cpp
  LIBS thermocell_controller thermocell_sim Boost::headers nlohmann_json::nlohmann_json PkgConfig::MODBUS PkgConfig::MOSQUITTO)
target_compile_definitions(e2e_tests PRIVATE THERMOCELL_DAEMON_BINARY="$<TARGET_FILE:thermocelld>"
  THERMOCELL_SIM_BINARY="$<TARGET_FILE:thermocell-sim>" THERMOCELL_CTL_BINARY="$<TARGET_FILE:thermocellctl>"
  THERMOCELL_RECON_BINARY="$<TARGET_FILE:thermocell-recon>"
  THERMOCELL_TEST_OUTPUT_DIR="${CMAKE_BINARY_DIR}/test-output")
add_dependencies(e2e_tests thermocelld thermocell-sim thermocellctl thermocell-recon)
add_subdirectory(fuzz)

# STEP and IGES parts through OpenCASCADE; the tests write their CAD files with it.
thermocell_test(cad_tests
  SOURCES unit/cad_import_test.cpp
  LIBS thermocell_reconstruction TKSTEP TKIGES TKXSBase TKPrim TKBO TKTopAlgo TKBRep TKG3d TKMath TKernel)
target_include_directories(cad_tests SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
