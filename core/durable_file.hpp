#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "core/error.hpp"

// Files that survive a crash at any instant (ARCHITECTURE.md "Job directory"):
// every layer that writes results (the job store, the field folder) writes them so.
namespace thermocell {

// A file of the job directory that could not be written or read; what() names the
// file, the step and the system's reason ("No space left on device").
class StorageError : public Error {
 public:
  using Error::Error;
};

// Throws StorageError naming `path`, `what` and errno's text when errno is set.
[[noreturn]] void fail_file(const std::filesystem::path& path, const std::string& what);
// Writes all of `data` to `fd`, retrying short writes and EINTR.
void write_all(int fd, std::string_view data, const std::filesystem::path& path);
// Writes `content` to `path` so that a reader sees the old file or the new one,
// never a part: a temporary in the same folder, fsync, rename, fsync of the folder.
void write_atomically(const std::filesystem::path& path, std::string_view content);
// fsync of a file or folder already written (a TIFF from OpenCV, a new folder).
void sync_path(const std::filesystem::path& path);

}  // namespace thermocell
