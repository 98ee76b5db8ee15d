#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <future>
#include <optional>
#include <thread>

#include <boost/asio/ip/tcp.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>

#include "core/asio_clock.hpp"
#include "drivers/kuka/kuka_robot.hpp"
#include "protocols/kuka_rsi.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "sim/robot/robot_simulator.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/free_port.hpp"

using namespace std::chrono_literals;
using namespace thermocell;
using drivers::Done;
using drivers::MoveDone;

using test::eventually;

namespace {

// The simulated clock runs 10x: moves of a second take a tenth.
constexpr double kScale = 10;

config::RobotLinkConfig link_config(config::RobotLinkConfig::EkiRole role = config::RobotLinkConfig::EkiRole::Client) {
  config::RobotLinkConfig link;
  link.eki_role = role;
  link.eki = {"127.0.0.1", 0};
  link.rsi = {"127.0.0.1", 0};
  link.eki_heartbeat_ms = 200;
  link.move_deadline_margin_s = 5;
  return link;
}

config::RealtimeConfig no_realtime() {
  config::RealtimeConfig rt;
  rt.policy = config::RealtimeConfig::Policy::Off;
  return rt;
}

Rigid3d pose(double x, double y, double z, double a = 180, double b = 0, double c = 180) {
  return from_kuka({x, y, z, a, b, c});
}

// The driver on its event loop and the simulated KRC, connected on loopback.
struct RobotCell {
  // `robot_address`: the only peer the driver accepts (the simulator is 127.0.0.1).
  explicit RobotCell(config::RobotSimulation simulation = {},
                     config::RobotLinkConfig::EkiRole role = config::RobotLinkConfig::EkiRole::Client,
                     std::string robot_address = {})
      : clock(kScale), binding(clock), link(link_config(role)) {
    link.eki.port = test::free_tcp_port();
    link.address = std::move(robot_address);
    robot.emplace(loop.io(), link, no_realtime(), clock);
    robot->set_fault_handler([this](const Fault& e) {
      faults.fetch_add(1);
      last_fault_status.store(static_cast<int>(e.status));
    });
    robot->rsi().start();  // binds port 0 first, so the simulator knows where to send
    sim::RobotSimulatorOptions options;
    options.link = link;
    options.link.rsi.port = robot->rsi().port();
    options.robot = simulation;
    options.home = pose(1000, 0, 1200);
    simulator.emplace(options, clock);
    simulator->start();
  }
  ~RobotCell() {
    loop.stop();
    if (simulator) simulator->stop();
  }

  drivers::Deadline soon(std::chrono::milliseconds ms = 3000ms) const { return clock.now() + ms * static_cast<int>(kScale); }
  drivers::Result<Done> configure() { return loop.call<Done>([&](auto done) { robot->configure(soon(), done); }); }
  drivers::Result<Done> activate() { return loop.call<Done>([&](auto done) { robot->activate(soon(), done); }); }
  void bring_up() {
    REQUIRE(configure().ok());
    REQUIRE(activate().ok());
  }
  drivers::Result<MoveDone> move(const Rigid3d& target, double speed_pct = 50) {
    drivers::MoveCommand m;
    m.base_from_tool_target = target;
    m.speed_pct = speed_pct;
    return loop.call<MoveDone>([&](auto done) { robot->move(m, soon(10000ms), done); });
  }

  ScaledClock clock;
  ClockBinding binding;
  config::RobotLinkConfig link;
  test::EventLoop loop;
  std::optional<drivers::kuka::KukaRobot> robot;
  std::optional<sim::RobotSimulator> simulator;
  std::atomic<int> faults{0};
  std::atomic<int> last_fault_status{0};
};

}  // namespace

TEST_CASE("Robot link: a move sequence against the simulated KRC, pose live over RSI", "[robot]") {
  RobotCell cell;
  cell.bring_up();
  const Rigid3d targets[] = {pose(1200, 100, 1100), pose(1200, -150, 1000, 170, 5, 175), pose(900, 0, 1250)};
  for (const Rigid3d& target : targets) {
    const auto done = cell.move(target);
    REQUIRE(done.ok());
    // $POS_ACT in position is the target, to the 4 decimals of the EKI message.
    CHECK((done.value().base_from_tool_actual.translation() - target.translation()).norm() < 1e-3);
    CHECK(rotation_angle_between(done.value().base_from_tool_actual, target) < 1e-5);
    // The RSI stream shows the robot there within a few cycles.
    CHECK(eventually([&] {
      const auto p = cell.robot->latest_pose();
      return p && (p->base_from_tool.translation() - target.translation()).norm() < 1e-3;
    }));
  }
  // Standing still: every RSI sample since the mark agrees.
  cell.robot->mark_standstill_reference();
  REQUIRE(eventually([&] { return cell.robot->standstill_report().samples >= 20; }));
  const auto still = cell.robot->standstill_report();
  CHECK(still.still);
  CHECK(still.max_translation_mm < 1e-3);

  const auto status = cell.simulator->status();
  CHECK(status.moves_received == 3);
  CHECK(status.moves_completed == 3);
  CHECK_FALSE(status.rsi_timed_out);
  const auto stats = cell.loop.get([&] { return cell.robot->statistics(); });
  CHECK(stats.moves_done == 3);
  CHECK(stats.rsi.packets > 20);
  CHECK(stats.rsi.answered > 20);
  CHECK(stats.rsi.parse_errors == 0);
  CHECK(stats.rsi.wrong_type == 0);
  CHECK(cell.faults == 0);
  // The simulated robot's true pose differs from the reported one by the thesis'
  // absolute error: 0.5-2.6 mm, plus a little drift.
  const double error_mm = (cell.simulator->true_pose().translation() - cell.simulator->reported_pose().translation()).norm();
  CHECK(error_mm >= 0.5 - 1e-6);
  CHECK(error_mm <= 2.7);
}

TEST_CASE("Robot link: the robot connects to us in the server role", "[robot]") {
  RobotCell cell({}, config::RobotLinkConfig::EkiRole::Server, "127.0.0.1");
  cell.bring_up();
  CHECK(cell.move(pose(1100, 50, 1150)).ok());
  CHECK(cell.simulator->status().eki_connections == 1);
}

TEST_CASE("Robot link: in the server role a peer at another address than the robot's is refused", "[robot]") {
  RobotCell cell({}, config::RobotLinkConfig::EkiRole::Server, "127.0.0.2");
  // The simulated KRC connects from 127.0.0.1: never served, so configure times out.
  CHECK_FALSE(cell.configure().ok());
  CHECK(cell.loop.get([&] { return cell.robot->statistics(); }).eki_refused_peers >= 1);
  CHECK(cell.loop.get([&] { return cell.robot->statistics(); }).eki_connections == 0);
}

TEST_CASE("Robot link: a disconnect mid-move is a typed error, the link comes back, the move is not repeated", "[robot]") {
  config::RobotSimulation simulation;
  simulation.faults.disconnect_in_move = 2;
  RobotCell cell(simulation);
  cell.bring_up();
  REQUIRE(cell.move(pose(1200, 0, 1200)).ok());
  const auto lost = cell.move(pose(1200, 400, 1200), 20);
  REQUIRE_FALSE(lost.ok());
  CHECK(lost.error().status == FaultStatus::Disconnected);
  CHECK_THAT(lost.error().detail, Catch::Contains("not resent"));
  CHECK(cell.faults >= 1);
  CHECK(cell.robot->state() == drivers::LifecycleState::Error);
  // The driver reconnects on its own; the sequencer configures and activates again.
  REQUIRE(eventually([&] { return cell.loop.get([&] { return cell.robot->statistics(); }).eki_connections == 2; }));
  REQUIRE(cell.configure().ok());
  REQUIRE(cell.activate().ok());
  REQUIRE(cell.move(pose(1000, 0, 1200)).ok());
  // Three moves reached the robot: the interrupted one was not sent again.
  CHECK(cell.simulator->status().moves_received == 3);
}

TEST_CASE("Robot link: a KRC that answers nothing but garbage is lost to the heartbeat, like a silent one", "[robot]") {
  for (const sim::LinkFault fault : {sim::LinkFault::Garbage, sim::LinkFault::Silent}) {
    RobotCell cell;
    cell.bring_up();
    cell.simulator->set_link_fault(fault);
    // Three heartbeats without a readable message.
    REQUIRE(eventually([&] { return cell.faults >= 1; }, std::chrono::milliseconds(5 * cell.link.eki_heartbeat_ms)));
    CHECK(cell.last_fault_status == static_cast<int>(FaultStatus::Disconnected));
    CHECK(cell.loop.get([&] { return cell.robot->statistics(); }).heartbeat_timeouts == 1);
    if (fault == sim::LinkFault::Garbage) CHECK(cell.loop.get([&] { return cell.robot->statistics(); }).protocol_errors >= 2);
  }
}

TEST_CASE("Robot link: stop works while a move is pending", "[robot]") {
  RobotCell cell;
  cell.bring_up();
  std::promise<drivers::Result<MoveDone>> moved;
  drivers::MoveCommand m;
  m.base_from_tool_target = pose(1200, 900, 1200);
  m.speed_pct = 5;  // seconds of motion
  cell.loop.run([&] { cell.robot->move(m, cell.soon(20000ms), [&](auto r) { moved.set_value(r); }); });
  REQUIRE(eventually([&] { return cell.simulator->status().moving; }));
  const auto stopped = cell.loop.call<Done>([&](auto done) { cell.robot->stop(cell.soon(), done); });
  CHECK(stopped.ok());
  const auto move = moved.get_future().get();
  REQUIRE_FALSE(move.ok());
  CHECK(move.error().status == FaultStatus::Cancelled);
  CHECK_FALSE(cell.simulator->status().moving);
  CHECK(cell.simulator->status().moves_completed == 0);
  // Stopped on the way: neither at the start nor at the target.
  const double y = cell.simulator->reported_pose().translation().y();
  CHECK(y > 0);
  CHECK(y < 900);
}

TEST_CASE("Robot link: a refused move and an E-stop are typed errors", "[robot]") {
  SECTION("refused") {
    config::RobotSimulation simulation;
    simulation.faults.refuse_move = 1;
    RobotCell cell(simulation);
    cell.bring_up();
    const auto r = cell.move(pose(1200, 0, 1200));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().status == FaultStatus::Refused);
    CHECK_THAT(r.error().detail, Catch::Contains("Software limit switch A3"));
    CHECK(cell.move(pose(1200, 0, 1200)).ok());  // the next one goes
  }
  SECTION("E-stop during the move") {
    config::RobotSimulation simulation;
    simulation.faults.estop_in_move = 1;
    RobotCell cell(simulation);
    cell.bring_up();
    const auto r = cell.move(pose(1200, 300, 1200), 20);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().status == FaultStatus::SafetyStop);
    REQUIRE(eventually([&] { return cell.faults > 0; }));
    CHECK(cell.last_fault_status == static_cast<int>(FaultStatus::SafetyStop));
    CHECK(cell.robot->state() == drivers::LifecycleState::Error);
    // With the E-stop still pressed, the robot cannot be activated.
    REQUIRE(cell.configure().ok());
    CHECK(cell.activate().error().status == FaultStatus::SafetyStop);
  }
}

TEST_CASE("Robot link: late RSI answers stop the robot after the KRC's timeout count", "[robot]") {
  config::RobotSimulation simulation;
  // Every answer is late for this robot (1 us window), so RSI stops after 100 in a row.
  simulation.rsi_reply_window_ms = 0.001;
  simulation.rsi_timeout_packets = 100;
  RobotCell cell(simulation);
  REQUIRE(cell.configure().ok());
  // Activation may already find the program stopped; either way nothing moves.
  const auto activated = cell.activate();
  if (activated.ok()) {
    const auto r = cell.move(pose(1200, 900, 1200), 5);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().status == FaultStatus::DeviceFault);
    CHECK_THAT(r.error().detail, Catch::Contains("RSI"));
    REQUIRE(eventually([&] { return cell.faults > 0; }));
  }
  REQUIRE(eventually([&] { return cell.simulator->status().rsi_timed_out; }));
  const auto status = cell.simulator->status();
  CHECK(status.rsi_delay == 100);  // exactly the timeout count, then RSI stopped
  CHECK_FALSE(status.rsi_running);
  CHECK_FALSE(status.moving);
  // Our side sees the robot fall silent.
  CHECK(eventually([&] { return !cell.robot->rsi().robot_sending(); }));
  CHECK(cell.loop.get([&] { return cell.robot->statistics(); }).rsi.silences >= 1);
}

TEST_CASE("Robot link: RSI corrections are clamped to the configured limits", "[robot]") {
  RobotCell cell;
  cell.bring_up();
  const std::uint64_t before = cell.simulator->status().rsi_answers;
  CHECK_FALSE(cell.robot->rsi().set_correction({10, 0, 0, 0, 0, 0}));  // 10 mm asked, 0.5 mm allowed
  REQUIRE(eventually([&] { return cell.simulator->status().last_correction_norm_mm > 0; }));
  CHECK(cell.simulator->status().last_correction_norm_mm == Approx(cell.link.rsi_max_correction_mm));
  CHECK(cell.simulator->status().rsi_answers > before);
  CHECK(cell.loop.get([&] { return cell.robot->statistics(); }).rsi.clamped_corrections == 1);
  CHECK(cell.robot->rsi().set_correction({0.1, 0, 0, 0, 0, 0}));  // within the limit: sent as asked
  REQUIRE(eventually([&] { return std::abs(cell.simulator->status().last_correction_norm_mm - 0.1) < 1e-9; }));
}

TEST_CASE("Robot link: the standstill check fails when the robot creeps", "[robot]") {
  config::RobotSimulation simulation;
  simulation.faults.creep_mm_s = 0.5;  // simulated time, 10x: 5 mm per real second
  RobotCell cell(simulation);
  cell.bring_up();
  REQUIRE(cell.move(pose(1200, 0, 1200)).ok());
  cell.robot->mark_standstill_reference();
  REQUIRE(eventually([&] { return cell.robot->standstill_report().max_translation_mm > 0.2; }));
  const auto report = cell.robot->standstill_report();
  CHECK_FALSE(report.still);
  CHECK(report.samples > 0);
}

TEST_CASE("Robot link: lost and garbled RSI packets are counted, never answered twice", "[robot]") {
  config::RobotSimulation simulation;
  simulation.faults.rsi_drop_every = 10;
  simulation.faults.rsi_garble_every = 7;  // a cycle both dropped and garbled is dropped
  RobotCell cell(simulation);
  cell.bring_up();
  REQUIRE(eventually([&] { return cell.loop.get([&] { return cell.robot->statistics(); }).rsi.packets > 120; }));
  const auto stats = cell.loop.get([&] { return cell.robot->statistics(); }).rsi;
  CHECK(stats.missed_cycles >= 10);  // every 10th IPOC never arrived
  CHECK(stats.parse_errors >= 10);   // every 7th was cut short
  CHECK(stats.answered <= stats.packets);
}

TEST_CASE("Robot link: a move past its deadline is a Timeout and the robot is stopped", "[robot]") {
  config::RobotSimulation simulation;
  simulation.max_speed_mm_s = 20;  // far slower than the driver's 2000 mm/s at 100 %
  RobotCell cell(simulation);
  cell.bring_up();
  // 300 mm at 50 %: the driver allows 0.3 s + 5 s margin (simulated), the robot needs 30 s.
  const auto r = cell.move(pose(1300, 0, 1200));
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::Timeout);
  CHECK_THAT(r.error().detail, Catch::Contains("stopping the robot"));
  CHECK(eventually([&] { return !cell.simulator->status().moving; }));
  CHECK(cell.simulator->status().moves_completed == 0);
}

TEST_CASE("Robot link: a peer that never answers fails configure with Timeout, never a hang", "[robot]") {
  const ScaledClock clock(kScale);
  const ClockBinding binding(clock);
  // A TCP server that accepts and stays silent, like a KRC whose program is not running.
  boost::asio::io_context silent_io;
  boost::asio::ip::tcp::acceptor silent(silent_io, {boost::asio::ip::make_address("127.0.0.1"), 0});
  boost::asio::ip::tcp::socket peer(silent_io);
  silent.async_accept(peer, [](const boost::system::error_code&) {});
  std::thread silent_thread([&] { silent_io.run(); });
  config::RobotLinkConfig link = link_config();
  link.eki.port = silent.local_endpoint().port();
  test::EventLoop loop;
  std::optional<drivers::kuka::KukaRobot> robot;
  robot.emplace(loop.io(), link, no_realtime(), clock);
  const auto r = loop.call<Done>([&](auto done) { robot->configure(clock.now() + 5s, done); });  // 0.5 s real
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::Timeout);
  CHECK_THAT(r.error().detail, Catch::Contains("is the KRL program running?"));
  CHECK(robot->state() == drivers::LifecycleState::Error);
  loop.stop();
  silent_io.stop();
  silent_thread.join();
}

TEST_CASE("RSI server: a taken port and a refused real-time policy are configuration errors naming the cause", "[robot]") {
  const SteadyClock clock;
  config::RobotLinkConfig link = link_config();
  drivers::kuka::RsiServer first(link, no_realtime(), clock);
  first.start();
  link.rsi.port = first.port();
  drivers::kuka::RsiServer second(link, no_realtime(), clock);
  try {
    second.start();
    FAIL("a second server bound the same port");
  } catch (const FaultException& e) {
    CHECK(e.fault().status == FaultStatus::ConfigurationError);
    CHECK_THAT(e.fault().detail, Catch::Contains("cannot listen on 127.0.0.1:" + std::to_string(first.port())));
  }
  // Enforce: a CPU the machine does not have is refused, and start() says so.
  config::RealtimeConfig enforce;
  enforce.policy = config::RealtimeConfig::Policy::Enforce;
  enforce.lock_memory = false;
  enforce.rsi_cpu = 1023;
  link.rsi.port = 0;
  drivers::kuka::RsiServer strict(link, enforce, clock);
  try {
    strict.start();
    FAIL("enforce accepted CPU 1023");
  } catch (const FaultException& e) {
    CHECK_THAT(e.fault().detail, Catch::Contains("CPU 1023 refused"));
    CHECK_THAT(e.fault().detail, Catch::Contains("enforce"));
  }
  CHECK_FALSE(strict.running());
}

namespace {

int udp_socket_from(const char* address) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_in local{};
  local.sin_family = AF_INET;
  ::inet_pton(AF_INET, address, &local.sin_addr);
  REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&local), sizeof(local)) == 0);
  const timeval wait{0, 300'000};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof(wait));
  return fd;
}

// Sends one valid <Rob> packet to the RSI server from `fd`; the answer, or "" after 300 ms.
std::string rob_exchange(int fd, std::uint16_t port, std::uint64_t ipoc) {
  rsi::RobotPacket packet;
  std::snprintf(packet.type.data(), packet.type.size(), "%s", "ImFree");
  packet.actual = {1000, 0, 1200, 180, 0, 180};
  packet.has_actual = true;
  packet.ipoc = ipoc;
  char datagram[2048];
  const std::size_t n = rsi::write_robot(packet, datagram, sizeof datagram);
  REQUIRE(n > 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::sendto(fd, datagram, n, 0, reinterpret_cast<sockaddr*>(&to), sizeof(to)) == static_cast<ssize_t>(n));
  char answer[2048];
  const ssize_t got = ::recv(fd, answer, sizeof answer, 0);
  return got > 0 ? std::string(answer, static_cast<std::size_t>(got)) : std::string();
}

}  // namespace

TEST_CASE("RSI server: datagrams from another address than the robot's are counted and never answered", "[robot]") {
  const SteadyClock clock;
  config::RobotLinkConfig link = link_config();
  link.address = "127.0.0.2";  // the robot; 127.0.0.1 is a stranger here
  drivers::kuka::RsiServer server(link, no_realtime(), clock);
  server.start();
  const int stranger = udp_socket_from("127.0.0.1");
  const int robot = udp_socket_from("127.0.0.2");
  CHECK(rob_exchange(stranger, server.port(), 1000).empty());
  CHECK_FALSE(server.latest().has_value());  // the stranger's pose was not published
  const std::string answer = rob_exchange(robot, server.port(), 1004);
  CHECK_THAT(answer, Catch::Contains("<IPOC>1004</IPOC>"));
  CHECK(eventually([&] { return server.statistics().answered == 1; }));  // counted after the send
  const auto stats = server.statistics();
  CHECK(stats.foreign_packets == 1);
  CHECK(stats.last_foreign_sender == 0x7F000001);
  CHECK(stats.packets == 1);
  ::close(stranger);
  ::close(robot);
}
