#include "controller/instance_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "core/error.hpp"

namespace thermocell::controller {

namespace {

std::string holder_of(int fd) {
  char buffer[32] = {};
  const ssize_t n = ::pread(fd, buffer, sizeof buffer - 1, 0);
  std::string pid = n > 0 ? std::string(buffer, static_cast<std::size_t>(n)) : std::string();
  while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
  return pid.empty() ? "another thermocelld" : "thermocelld pid " + pid;
}

}  // namespace

InstanceLock::InstanceLock(const std::vector<Claim>& claims) {
  for (const auto& [file, what] : claims) {
    std::error_code ec;
    std::filesystem::create_directories(file.parent_path(), ec);
    const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) throw Error("cannot open the instance lock " + file.string() + ": " + std::strerror(errno));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int error = errno;
      const std::string holder = error == EWOULDBLOCK ? holder_of(fd) : std::string();
      ::close(fd);
      for (const int held : fds_) ::close(held);
      if (error == EWOULDBLOCK) {
        throw Error(holder + " already uses " + what + " (it holds " + file.string() +
                    "); refusing to start a second daemon on it");
      }
      throw Error("cannot lock " + file.string() + ": " + std::strerror(error));
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
      // The lock holds without the pid; only the message of a second daemon is poorer.
    }
    fds_.push_back(fd);
  }
}

InstanceLock::~InstanceLock() {
  for (const int fd : fds_) ::close(fd);
}

}  // namespace thermocell::controller
