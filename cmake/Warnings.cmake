include_guard(GLOBAL)
add_library(thermocell_warnings INTERFACE)
target_compile_options(thermocell_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual -Wimplicit-fallthrough
  $<$<BOOL:${THERMOCELL_WERROR}>:-Werror>)

# Adds a project library or executable with the project's include root and warnings.
function(thermocell_target_defaults target)
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${THERMOCELL_ROOT}>)
  target_link_libraries(${target} PRIVATE thermocell_warnings)
endfunction()
