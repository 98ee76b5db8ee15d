#pragma once

#include <sys/mount.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>

// A size-limited filesystem of the test's own (tmpfs with size=, so root is
// needed), unmounted at the end. Where it cannot be mounted, mounted() is false and
// the test has printed THERMOCELL-SKIP with the reason: ctest reports it skipped,
// never passed.
namespace thermocell::test {

class SmallFilesystem {
 public:
  // `at` is created; `size` as tmpfs takes it ("256k", "48m").
  SmallFilesystem(std::filesystem::path at, const std::string& size) : at_(std::move(at)) {
    std::filesystem::create_directories(at_);
    mounted_ = ::mount("tmpfs", at_.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
    if (!mounted_) {
      std::cout << "THERMOCELL-SKIP: cannot mount a " << size << " tmpfs on " << at_.string() << " (" << std::strerror(errno)
                << "; needs root): this case did not run\n";
    }
  }
  ~SmallFilesystem() {
    if (mounted_) ::umount2(at_.c_str(), MNT_DETACH);
  }
  SmallFilesystem(const SmallFilesystem&) = delete;
  SmallFilesystem& operator=(const SmallFilesystem&) = delete;
  bool mounted() const { return mounted_; }
  const std::filesystem::path& path() const { return at_; }

 private:
  std::filesystem::path at_;
  bool mounted_ = false;
};

}  // namespace thermocell::test
