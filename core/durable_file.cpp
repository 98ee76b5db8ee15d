#include "core/durable_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace thermocell {
namespace fs = std::filesystem;

[[noreturn]] void fail_file(const fs::path& path, const std::string& what) {
  throw StorageError(path.string() + ": " + what + (errno != 0 ? std::string(": ") + std::strerror(errno) : ""));
}

void write_all(int fd, std::string_view data, const fs::path& path) {
  while (!data.empty()) {
    const ssize_t n = ::write(fd, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      fail_file(path, "write failed");
    }
    data.remove_prefix(static_cast<std::size_t>(n));
  }
}

void sync_path(const fs::path& path) {
  errno = 0;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail_file(path, "cannot open to sync");
  const int r = ::fsync(fd);
  ::close(fd);
  if (r != 0) fail_file(path, "fsync failed");
}

void write_atomically(const fs::path& path, std::string_view content) {
  errno = 0;
  const fs::path temporary = path.string() + ".tmp";
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail_file(temporary, "cannot create");
  // A temporary left by a failed write would hold the space a resume needs.
  try {
    write_all(fd, content, temporary);
  } catch (...) {
    ::close(fd);
    ::unlink(temporary.c_str());
    throw;
  }
  if (::fsync(fd) != 0) {
    const int reason = errno;
    ::close(fd);
    ::unlink(temporary.c_str());
    errno = reason;
    fail_file(temporary, "fsync failed");
  }
  ::close(fd);
  if (::rename(temporary.c_str(), path.c_str()) != 0) fail_file(path, "rename failed");
  sync_path(path.parent_path().empty() ? fs::path(".") : path.parent_path());
}

}  // namespace thermocell
