#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>

#include "reconstruction/lockin/tiff_header.hpp"

// A TIFF's header and directory chain, as read before any page is decoded. Only
// std::runtime_error may come out, and no read past the input.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  try {
    thermocell::read_tiff_pages(in, size, "fuzz.tiff", 64);
  } catch (const std::runtime_error&) {
  }
  return 0;
}
