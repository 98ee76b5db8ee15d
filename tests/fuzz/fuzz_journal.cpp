#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "controller/job_store.hpp"
#include "core/durable_file.hpp"

// A job's journal.jsonl, read as `jobs` and a resume read it. Only StorageError
// may come out (a damaged record), whatever the bytes.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("thermocell-fuzz-journal-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  {
    std::ofstream out(dir / "journal.jsonl", std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const thermocell::controller::Journal journal(dir / "journal.jsonl", true);
    for (const auto& record : journal.records()) (void)record.value("event", "");
  } catch (const thermocell::StorageError&) {
  }
  return 0;
}
