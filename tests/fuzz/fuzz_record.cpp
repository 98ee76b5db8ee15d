#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "reconstruction/lockin/record.hpp"

// A frame record's CSV (header, column line, rows) with a raw data file of 4 KiB
// beside it. Only std::runtime_error may come out; frames are read while they last.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("thermocell-fuzz-record-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::ofstream(d / "r.raw", std::ios::binary) << std::string(4096, '\x01');
    return d;
  }();
  {
    std::ofstream out(dir / "r.csv", std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    thermocell::RecordReader reader(dir / "r.csv");
    thermocell::RecordedFrame frame;
    while (reader.next(frame)) {
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
