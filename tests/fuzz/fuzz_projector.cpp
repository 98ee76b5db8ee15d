#include <cstdint>
#include <string_view>

#include "config/load.hpp"
#include "protocols/projector_dialect.hpp"

// A reply line from the projector, against the shipped dialect's patterns.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const thermocell::projector::ReplyParser parser(
      thermocell::config::load_projector_dialect(THERMOCELL_SOURCE_DIR "/config/projectors/lap-default.yaml"));
  parser.parse(std::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
