#pragma once

#include <filesystem>
#include <string>
#include <vector>

// One daemon per operator socket and per jobs root. A second one would delete the
// first one's socket, drive the same devices and write into the same journals; it
// refuses before it touches any of them.
namespace thermocell::controller {

class InstanceLock {
 public:
  struct Claim {
    std::filesystem::path lock_file;
    std::string what;  // for the message: "the operator socket /run/..."
  };
  // Takes an exclusive lock on each file (created if missing, with this process'
  // pid in it). Throws Error naming what is held, by which pid, and the lock file.
  // The kernel drops the locks when the process ends, however it ends.
  explicit InstanceLock(const std::vector<Claim>& claims);
  ~InstanceLock();
  InstanceLock(const InstanceLock&) = delete;
  InstanceLock& operator=(const InstanceLock&) = delete;

 private:
  std::vector<int> fds_;
};

}  // namespace thermocell::controller
