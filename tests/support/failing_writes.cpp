// Writes that fail on request, for the storage tests: a shared library that a test
// executable links, whose write(), fsync() and fdatasync() stand in front of the C
// library's (the dynamic linker takes the first definition in load order). Every
// file the product writes goes through these calls (core/durable_file.cpp, the
// journal in controller/job_store.cpp), so a
// disk that answers EIO, or ENOSPC at one file alone, is reproduced exactly where
// a real one would answer it, without a block device or root.
#include "tests/support/failing_writes.hpp"

#include <dlfcn.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <mutex>
#include <string>

namespace {

using WriteFn = ssize_t (*)(int, const void*, size_t);
using SyncFn = int (*)(int);
using thermocell::test::FailingCalls;

std::mutex g_mutex;
std::string g_match;                // empty: nothing fails
int g_error = 0;
FailingCalls g_calls = FailingCalls::WritesAndSyncs;
std::atomic<bool> g_armed = false;  // read without the mutex on every call
std::atomic<long> g_failed = 0;

WriteFn real_write() {
  static const auto fn = reinterpret_cast<WriteFn>(dlsym(RTLD_NEXT, "write"));
  return fn;
}
SyncFn real_fsync() {
  static const auto fn = reinterpret_cast<SyncFn>(dlsym(RTLD_NEXT, "fsync"));
  return fn;
}
SyncFn real_fdatasync() {
  static const auto fn = reinterpret_cast<SyncFn>(dlsym(RTLD_NEXT, "fdatasync"));
  return fn;
}

// The error to answer for `fd`, or 0: only regular files whose path holds the match.
int error_for(int fd, bool sync) {
  if (!g_armed.load(std::memory_order_acquire)) return 0;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) return 0;
  std::array<char, 4096> path{};
  const std::string link = "/proc/self/fd/" + std::to_string(fd);
  const ssize_t n = ::readlink(link.c_str(), path.data(), path.size() - 1);
  if (n <= 0) return 0;
  const std::lock_guard lock(g_mutex);
  if (sync ? g_calls == FailingCalls::Writes : g_calls == FailingCalls::Syncs) return 0;
  if (g_match.empty() || std::string(path.data(), static_cast<std::size_t>(n)).find(g_match) == std::string::npos) return 0;
  ++g_failed;
  return g_error;
}

}  // namespace

extern "C" {

ssize_t write(int fd, const void* data, size_t size) {
  if (const int e = error_for(fd, false)) {
    errno = e;
    return -1;
  }
  return real_write()(fd, data, size);
}

int fsync(int fd) {
  if (const int e = error_for(fd, true)) {
    errno = e;
    return -1;
  }
  return real_fsync()(fd);
}

int fdatasync(int fd) {
  if (const int e = error_for(fd, true)) {
    errno = e;
    return -1;
  }
  return real_fdatasync()(fd);
}

}  // extern "C"

namespace thermocell::test {

void fail_writes(const std::string& path_contains, int error, FailingCalls calls) {
  const std::lock_guard lock(g_mutex);
  g_match = path_contains;
  g_error = error;
  g_calls = calls;
  g_armed.store(!path_contains.empty() && error != 0, std::memory_order_release);
}

long failed_writes() { return g_failed.load(); }

}  // namespace thermocell::test
