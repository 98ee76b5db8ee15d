// tools/bench rsi --listen, the README's way to measure the RSI server against a
// real KRC: here the robot side is the test's own UDP peer on loopback, sending RSI
// robot packets every 4 ms and counting the answers that carry its IPOC.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <future>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "protocols/kuka_rsi.hpp"
#include "tests/support/run_command.hpp"

using namespace thermocell;
using namespace std::chrono_literals;

namespace {

// A UDP port free on loopback now, for the bench to bind.
std::uint16_t free_udp_port() {
  const int s = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t length = sizeof(a);
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &length);
  ::close(s);
  return ntohs(a.sin_port);
}

// The robot side: RSI packets to 127.0.0.1:port every 4 ms until `stop`, for at most
// 30 s; the answers whose IPOC is one the peer sent.
int robot_peer(std::uint16_t port, const std::atomic<bool>& stop) {
  const int s = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_in bench{};
  bench.sin_family = AF_INET;
  bench.sin_port = htons(port);
  bench.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  rsi::RobotPacket packet;
  std::snprintf(packet.type.data(), packet.type.size(), "ImFree");
  packet.has_actual = true;
  char buffer[2048];
  int answered = 0;
  const auto end = std::chrono::steady_clock::now() + 30s;
  for (std::uint64_t ipoc = 1000; !stop && std::chrono::steady_clock::now() < end; ipoc += 4) {
    packet.ipoc = ipoc;
    const std::size_t n = rsi::write_robot(packet, buffer, sizeof(buffer));
    ::sendto(s, buffer, n, 0, reinterpret_cast<const sockaddr*>(&bench), sizeof(bench));
    pollfd fd{s, POLLIN, 0};
    while (::poll(&fd, 1, 4) == 1) {
      const ssize_t got = ::recv(s, buffer, sizeof(buffer), 0);
      if (got <= 0) break;
      rsi::SensorPacket answer;
      if (rsi::parse_sensor(std::string_view(buffer, static_cast<std::size_t>(got)), answer) == rsi::ParseError::None &&
          answer.ipoc >= 1000 && answer.ipoc <= ipoc) {
        ++answered;
      }
    }
  }
  ::close(s);
  return answered;
}

// The bench's figure `metric` from its JSON lines, or -1.
double figure(const std::string& out, const std::string& metric) {
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_object() && j.value("metric", "") == metric) return j.value("value", -1.0);
  }
  return -1;
}

}  // namespace

TEST_CASE("tools/bench rsi --listen serves the robot --robot names, or else the first sender", "[cli][rsi]") {
  for (const std::string robot : {" --robot 127.0.0.1", ""}) {
    INFO("options:" << robot);
    const std::uint16_t port = free_udp_port();
    std::atomic<bool> stop{false};
    auto bench = std::async(std::launch::async, [&] {
      const auto r = test::run_command(std::string(THERMOCELL_BENCH_BINARY) + " rsi --listen " + std::to_string(port) +
                                       " --cycles 300 --cycle-ms 4" + robot);
      stop = true;
      return r;
    });
    std::this_thread::sleep_for(200ms);  // the bench binds its port
    const int answered = robot_peer(port, stop);
    const test::CommandRun r = bench.get();
    INFO(r.out);
    CHECK(r.exit_code == 0);
    CHECK(figure(r.out, "packets") >= 300);
    CHECK(answered >= 250);
    CHECK(r.out.find("terminate") == std::string::npos);
  }
}

TEST_CASE("tools/bench rsi --listen with a robot address that is none says so and exits non-zero", "[cli][rsi]") {
  const test::CommandRun r = test::run_command(std::string(THERMOCELL_BENCH_BINARY) + " rsi --listen " +
                                               std::to_string(free_udp_port()) + " --cycles 10 --robot not-an-address");
  INFO(r.out);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Catch::Contains("'not-an-address' is not an IPv4 address"));
  CHECK_THAT(r.out, !Catch::Contains("terminate called"));
}
