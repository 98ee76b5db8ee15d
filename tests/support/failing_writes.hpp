#pragma once

#include <string>

// Writes that fail on request (tests/support/failing_writes.cpp, linked as the
// shared library thermocell_failing_writes): from the call on, every write(), and
// every fsync() and fdatasync(), to a regular file whose path contains
// `path_contains` fails with `error` (EIO, ENOSPC); an empty match stops it. A
// FailingWrites scope restores working writes however the test ends.
namespace thermocell::test {

// Syncs alone: the data was accepted and the disk fails to store it, the case
// where a write that "succeeded" is lost (fsync(2), "EIO").
enum class FailingCalls { WritesAndSyncs, Writes, Syncs };

void fail_writes(const std::string& path_contains, int error, FailingCalls calls = FailingCalls::WritesAndSyncs);
// Calls answered with the error so far: a test shows the failure was met.
long failed_writes();

class FailingWrites {
 public:
  FailingWrites(const std::string& path_contains, int error, FailingCalls calls = FailingCalls::WritesAndSyncs) {
    fail_writes(path_contains, error, calls);
  }
  ~FailingWrites() { fail_writes("", 0); }
  FailingWrites(const FailingWrites&) = delete;
  FailingWrites& operator=(const FailingWrites&) = delete;
};

}  // namespace thermocell::test
