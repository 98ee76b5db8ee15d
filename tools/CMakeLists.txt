# Command-line programs; the scripts beside this file (setup, demo, test, bench)
# drive the build.
add_executable(thermocell-recon recon/thermocell_recon.cpp)
thermocell_target_defaults(thermocell-recon)
target_link_libraries(thermocell-recon PRIVATE thermocell_controller thermocell_config thermocell_reconstruction opencv_imgcodecs CLI11::CLI11 nlohmann_json::nlohmann_json)

add_executable(thermocell-calib recon/thermocell_calib.cpp)
thermocell_target_defaults(thermocell-calib)
target_link_libraries(thermocell-calib PRIVATE thermocell_config thermocell_reconstruction opencv_imgcodecs CLI11::CLI11 nlohmann_json::nlohmann_json)

add_executable(thermocell-sim sim/thermocell_sim.cpp)
thermocell_target_defaults(thermocell-sim)
target_link_libraries(thermocell-sim PRIVATE thermocell_controller thermocell_sim thermocell_config CLI11::CLI11 nlohmann_json::nlohmann_json)

add_executable(thermocellctl ctl/thermocellctl.cpp)
thermocell_target_defaults(thermocellctl)
target_link_libraries(thermocellctl PRIVATE Boost::headers CLI11::CLI11 nlohmann_json::nlohmann_json)

add_executable(thermocell-plan plan/thermocell_plan.cpp)
thermocell_target_defaults(thermocell-plan)
target_link_libraries(thermocell-plan PRIVATE thermocell_reconstruction thermocell_config CLI11::CLI11 nlohmann_json::nlohmann_json)

# tools/bench only; the sanitizer builds leave them out (tools/test).
if(THERMOCELL_BENCHMARKS)
  add_executable(thermocell-bench benchmarks/thermocell_bench.cpp benchmarks/pnp_bench.cpp benchmarks/lockin_bench.cpp benchmarks/spots_bench.cpp benchmarks/texture_bench.cpp
    benchmarks/modbus_bench.cpp benchmarks/rsi_bench.cpp benchmarks/camera_bench.cpp benchmarks/plan_bench.cpp benchmarks/web_bench.cpp
    benchmarks/depth_bench.cpp)
  thermocell_target_defaults(thermocell-bench)
  target_compile_definitions(thermocell-bench PRIVATE THERMOCELL_SOURCE_DIR="${THERMOCELL_ROOT}")
  target_link_libraries(thermocell-bench PRIVATE thermocell_controller thermocell_sequencer thermocell_reconstruction thermocell_drivers thermocell_sim thermocell_config opencv_imgproc CLI11::CLI11 nlohmann_json::nlohmann_json)

  add_executable(thermocell-soak soak/thermocell_soak.cpp)
  thermocell_target_defaults(thermocell-soak)
  target_compile_definitions(thermocell-soak PRIVATE THERMOCELL_SOURCE_DIR="${THERMOCELL_ROOT}"
    THERMOCELL_DAEMON_BINARY="$<TARGET_FILE:thermocelld>")
  target_link_libraries(thermocell-soak PRIVATE thermocell_sim thermocell_config Boost::headers CLI11::CLI11 nlohmann_json::nlohmann_json yaml-cpp)
  add_dependencies(thermocell-soak thermocelld)
endif()

# Writes the STEP demo's part (config/parts/fuselage-window.step).
add_executable(thermocell-cad-part cad/thermocell_cad_part.cpp)
thermocell_target_defaults(thermocell-cad-part)
target_include_directories(thermocell-cad-part SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(thermocell-cad-part PRIVATE TKSTEP TKXSBase TKPrim TKBO TKTopAlgo TKBRep TKG3d TKMath TKernel CLI11::CLI11)
