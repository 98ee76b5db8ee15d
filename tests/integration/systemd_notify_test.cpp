// thermocelld speaks systemd's notification protocol: the test plays systemd with
// a datagram socket in NOTIFY_SOCKET and a 200 ms watchdog, and reads what arrives.
#include <catch2/catch.hpp>

#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <vector>

#include "tests/support/temp_dir.hpp"

namespace {

std::vector<std::string> receive_for(int fd, std::chrono::milliseconds span) {
  std::vector<std::string> messages;
  const auto end = std::chrono::steady_clock::now() + span;
  while (std::chrono::steady_clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 20) <= 0) continue;
    char buffer[4096];
    const ssize_t n = ::recv(fd, buffer, sizeof(buffer), 0);
    if (n > 0) messages.emplace_back(buffer, static_cast<std::size_t>(n));
  }
  return messages;
}

std::size_t count_with(const std::vector<std::string>& messages, const std::string& text) {
  std::size_t n = 0;
  for (const auto& m : messages) n += m.find(text) != std::string::npos ? 1 : 0;
  return n;
}

}  // namespace

TEST_CASE("Daemon: READY once serving, the watchdog fed from the loop, STOPPING on SIGTERM", "[systemd]") {
  thermocell::test::TempDir dir;
  const std::string socket_path = (dir.path() / "notify").string();
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  REQUIRE(fd >= 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  REQUIRE(socket_path.size() < sizeof(address.sun_path));
  socket_path.copy(address.sun_path, socket_path.size());
  REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0);

  const std::string cell = (thermocell::test::source_dir() / "config/cells/demo.yaml").string();
  const std::string operator_socket = (dir.path() / "ctl.sock").string();
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::setenv("NOTIFY_SOCKET", socket_path.c_str(), 1);
    ::setenv("WATCHDOG_USEC", "200000", 1);
    ::unsetenv("WATCHDOG_PID");
    ::setenv("THERMOCELL_LOG_LEVEL", "warn", 1);
    ::execl(THERMOCELL_DAEMON_BINARY, THERMOCELL_DAEMON_BINARY, "--config", cell.c_str(), "--socket", operator_socket.c_str(),
            static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto running = receive_for(fd, std::chrono::milliseconds(2500));
  CHECK(count_with(running, "READY=1") == 1);
  CHECK(count_with(running, "STATUS=ready: cell demo-cell, state Stopped") == 1);
  // Every 100 ms for 2.5 s, less the simulators' start-up: well over five.
  CHECK(count_with(running, "WATCHDOG=1") >= 5);
  ::kill(child, SIGTERM);
  const auto stopping = receive_for(fd, std::chrono::milliseconds(500));
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  CHECK(count_with(stopping, "STOPPING=1") == 1);
  ::close(fd);
}
