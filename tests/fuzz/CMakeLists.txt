# Fuzz targets (README.md). With THERMOCELL_FUZZ (clang, tools/fuzz) each links
# libFuzzer; otherwise each links replay_main.cpp and ctest replays its corpus.
set(THERMOCELL_FUZZ_TARGETS
  fuzz_mesh:thermocell_reconstruction
  fuzz_modbus:thermocell_protocols
  fuzz_eki:thermocell_protocols
  fuzz_rsi:thermocell_protocols
  fuzz_projector:thermocell_config
  fuzz_plan:thermocell_config
  fuzz_tiff:thermocell_reconstruction
  fuzz_record:thermocell_reconstruction
  fuzz_journal:thermocell_controller)

foreach(entry IN LISTS THERMOCELL_FUZZ_TARGETS)
  string(REPLACE ":" ";" parts "${entry}")
  list(GET parts 0 target)
  list(GET parts 1 library)
  if(THERMOCELL_FUZZ)
    add_executable(${target} ${target}.cpp)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${target} ${target}.cpp replay_main.cpp)
    add_test(NAME "fuzz corpus: ${target}"
      COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
  endif()
  thermocell_target_defaults(${target})
  target_link_libraries(${target} PRIVATE ${library})
  target_compile_definitions(${target} PRIVATE THERMOCELL_SOURCE_DIR="${THERMOCELL_ROOT}")
endforeach()
