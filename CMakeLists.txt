cmake_minimum_required(VERSION 3.25)
project(thermocell VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(THERMOCELL_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
option(THERMOCELL_BUILD_TESTS "Build the test suite" ON)
option(THERMOCELL_BENCHMARKS "Build thermocell-bench and thermocell-soak (tools/bench); no test runs them" ON)
option(THERMOCELL_FUZZ "Link the fuzz targets with libFuzzer (clang; tools/fuzz)" OFF)

include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)

# Every target includes with paths from the repository root ("core/clock.hpp"),
# so the first path component of an include names the layer; tools/check-layers
# relies on that.
set(THERMOCELL_ROOT ${CMAKE_CURRENT_SOURCE_DIR})

# Layers, bottom-up (ARCHITECTURE.md "Layout"). Each folder adds one library whose
# link dependencies name only the layers below it.
add_subdirectory(core)
add_subdirectory(reconstruction)
add_subdirectory(protocols)
add_subdirectory(config)
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(sequencer)
add_subdirectory(controller)
add_subdirectory(tools)

if(THERMOCELL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
