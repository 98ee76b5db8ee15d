// tools/bench rsi: thermocell's RSI answer against the robot simulator (or, with
// --listen, any robot-side peer such as a real KRC): receive-to-send latency
// percentiles, late answers, missed cycles, the robot's own Delay count, with the
// other core kept busy; and the EKI command round trip (move sent to Accepted).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <iostream>
#include <optional>
#include <string>
#include <thread>

#include "core/error.hpp"
#include "drivers/kuka/kuka_robot.hpp"
#include "protocols/kuka_rsi.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "sim/robot/robot_simulator.hpp"
#include "tests/support/event_loop.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

using namespace std::chrono_literals;

// Keeps one core busy for the run: the RSI answer must not depend on an idle machine.
class CoreLoad {
 public:
  explicit CoreLoad(int cpu) {
    thread_ = std::thread([this, cpu] {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(static_cast<unsigned>(cpu), &set);
      pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
      double x = 1;
      while (!done_.load(std::memory_order_relaxed)) x = std::sqrt(x + 1.0);
      sink_ = x;
    });
  }
  ~CoreLoad() {
    done_ = true;
    thread_.join();
  }

 private:
  std::atomic<bool> done_{false};
  std::thread thread_;
  volatile double sink_ = 0;
};

void emit_rsi(const std::string& case_name, const drivers::kuka::RsiServer& rsi) {
  const auto stats = rsi.statistics();
  const auto latency = rsi.latency();
  emit("rsi", case_name, "packets", static_cast<double>(stats.packets), "packets");
  emit("rsi", case_name, "latency_p50_us", latency.percentile_us(0.5), "us");
  emit("rsi", case_name, "latency_p99_us", latency.percentile_us(0.99), "us");
  emit("rsi", case_name, "latency_p999_us", latency.percentile_us(0.999), "us");
  emit("rsi", case_name, "latency_max_us", static_cast<double>(latency.max_us), "us");
  emit("rsi", case_name, "late_replies", static_cast<double>(stats.late_replies), "packets");
  emit("rsi", case_name, "missed_cycles", static_cast<double>(stats.missed_cycles), "cycles");
  emit("rsi", case_name, "parse_errors", static_cast<double>(stats.parse_errors), "packets");
  emit("rsi", case_name, "robot_delay_max", static_cast<double>(stats.max_robot_delay), "packets");
  emit("rsi", case_name, "sched_fifo", stats.realtime ? 1 : 0, "bool");
  emit("rsi", case_name, "memory_locked", stats.memory_locked ? 1 : 0, "bool");
  // The target: p99.9 under 1 ms, well inside the 4 ms cycle.
  emit("rsi", case_name, "ratio_p999_to_1ms", latency.percentile_us(0.999) / 1000.0, "ratio");
}

// As a cell would run it: SCHED_FIFO when the user may have it, memory locked, and
// the RSI thread on core 0 while the load runs on the other core.
config::RealtimeConfig bench_realtime() {
  config::RealtimeConfig rt;
  rt.policy = config::RealtimeConfig::Policy::BestEffort;
  rt.lock_memory = true;
  rt.rsi_cpu = std::thread::hardware_concurrency() > 1 ? 0 : -1;
  return rt;
}

}  // namespace

namespace {

// The IPv4 address of the first datagram that reaches `port` within `wait`, or
// nothing. That datagram is not answered: the robot counts one late packet.
std::optional<std::string> first_sender(std::uint16_t port, std::chrono::seconds wait) {
  const int s = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (s < 0) return std::nullopt;
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  address.sin_addr.s_addr = htonl(INADDR_ANY);
  std::optional<std::string> sender;
  if (::bind(s, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0) {
    pollfd fd{s, POLLIN, 0};
    if (::poll(&fd, 1, static_cast<int>(std::chrono::milliseconds(wait).count())) == 1) {
      char datagram[rsi::kMaxPacketBytes];
      sockaddr_in peer{};
      socklen_t length = sizeof(peer);
      if (::recvfrom(s, datagram, sizeof(datagram), 0, reinterpret_cast<sockaddr*>(&peer), &length) >= 0) {
        char text[INET_ADDRSTRLEN] = {};
        if (inet_ntop(AF_INET, &peer.sin_addr, text, sizeof(text)) != nullptr) sender = text;
      }
    }
  }
  ::close(s);
  return sender;
}

}  // namespace

// `robot`: the one sender served; empty, the first that sends (a KRC's RSI, or any
// robot-side peer such as ros-industrial's kuka_rsi_simulator).
int run_rsi_listen(std::uint16_t port, long cycles, int cycle_ms, const std::string& robot) {
  const SteadyClock clock;
  config::RobotLinkConfig link;
  link.rsi = {"0.0.0.0", port};
  link.rsi_cycle_ms = cycle_ms;
  link.address = robot;
  if (link.address.empty()) {
    std::cerr << "thermocell-bench rsi: waiting up to 60 s on UDP port " << port << " for the robot's first packet\n";
    const std::optional<std::string> sender = first_sender(port, std::chrono::seconds(60));
    if (!sender) {
      std::cerr << "thermocell-bench rsi: no RSI packet reached UDP port " << port << " within 60 s\n";
      return 1;
    }
    link.address = *sender;
    std::cerr << "thermocell-bench rsi: serving " << link.address << ", the first sender, and no other\n";
  }
  drivers::kuka::RsiServer rsi(link, bench_realtime(), clock);
  try {
    rsi.start();
  } catch (const Error& e) {
    std::cerr << "thermocell-bench rsi: " << e.what() << "\n";
    return 1;
  }
  std::cerr << "thermocell-bench rsi: serving RSI on UDP port " << rsi.port() << ", waiting for " << cycles << " packets\n";
  auto last_progress = std::chrono::steady_clock::now();
  std::uint64_t last_packets = 0;
  while (rsi.statistics().packets < static_cast<std::uint64_t>(cycles)) {
    std::this_thread::sleep_for(100ms);
    const std::uint64_t packets = rsi.statistics().packets;
    if (packets != last_packets) {
      last_packets = packets;
      last_progress = std::chrono::steady_clock::now();
    } else if (std::chrono::steady_clock::now() - last_progress > 60s) {
      std::cerr << "thermocell-bench rsi: no packet for 60 s after " << packets << "; giving up\n";
      break;
    }
  }
  rsi.stop();
  emit_rsi("external peer, " + std::to_string(cycle_ms) + " ms", rsi);
  return 0;
}

int run_rsi_bench(long cycles, int cycle_ms) {
  const SteadyClock clock;
  test::EventLoop loop;
  config::RobotLinkConfig link;
  link.eki = {"127.0.0.1", 0};
  link.rsi = {"127.0.0.1", 0};
  link.rsi_cycle_ms = cycle_ms;
  {
    // The EKI port must be known to both sides before either starts.
    boost::asio::ip::tcp::acceptor probe(loop.io(), {boost::asio::ip::make_address("127.0.0.1"), 0});
    link.eki.port = probe.local_endpoint().port();
  }
  drivers::kuka::KukaRobot robot(loop.io(), link, bench_realtime(), clock);
  robot.rsi().start();
  sim::RobotSimulatorOptions options;
  options.link = link;
  options.link.rsi.port = robot.rsi().port();
  options.home = from_kuka({1000, 0, 1200, 180, 0, 180});
  sim::RobotSimulator simulator(options, clock);
  simulator.start();
  const auto ok = [](const drivers::Result<>& r, const char* what) {
    if (!r.ok()) {
      std::cerr << "thermocell-bench rsi: " << what << ": " << r.error().to_string() << "\n";
      return false;
    }
    return true;
  };
  if (!ok(loop.call<drivers::Done>([&](auto done) { robot.configure(clock.now() + 5s, done); }), "configure") ||
      !ok(loop.call<drivers::Done>([&](auto done) { robot.activate(clock.now() + 5s, done); }), "activate")) {
    return 1;
  }

  // EKI round trip: small moves at full speed, move sent to Accepted.
  std::vector<double> round_trip_ms;
  for (int i = 0; i < 50; ++i) {
    drivers::MoveCommand m;
    m.base_from_tool_target = from_kuka({1000.0 + (i % 2), 0, 1200, 180, 0, 180});
    m.speed_pct = 100;
    const auto r = loop.call<drivers::MoveDone>([&](auto done) { robot.move(m, clock.now() + 5s, done); });
    if (!r.ok()) {
      std::cerr << "thermocell-bench rsi: move: " << r.error().to_string() << "\n";
      return 1;
    }
    round_trip_ms.push_back(robot.statistics().last_move_round_trip_s * 1000);
  }
  emit("rsi", "eki move to Accepted", "round_trip_p50_ms", percentile(round_trip_ms, 50), "ms");
  emit("rsi", "eki move to Accepted", "round_trip_p99_ms", percentile(round_trip_ms, 99), "ms");

  // RSI for `cycles` cycles with the other core loaded.
  const std::uint64_t start_packets = robot.rsi().statistics().packets;
  {
    const CoreLoad load(std::thread::hardware_concurrency() > 1 ? 1 : 0);
    while (robot.rsi().statistics().packets - start_packets < static_cast<std::uint64_t>(cycles) &&
           !simulator.status().rsi_timed_out) {
      std::this_thread::sleep_for(50ms);
    }
  }
  const auto status = simulator.status();
  const std::string case_name = "simulator, " + std::to_string(cycle_ms) + " ms, other core loaded";
  emit_rsi(case_name, robot.rsi());
  emit("rsi", case_name, "robot_counted_late", static_cast<double>(status.rsi_delay), "packets");
  emit("rsi", case_name, "robot_rsi_timed_out", status.rsi_timed_out ? 1 : 0, "bool");
  loop.stop();
  simulator.stop();
  return 0;
}

}  // namespace thermocell::bench
