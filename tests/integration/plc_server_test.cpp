#include <catch2/catch.hpp>

#include <modbus.h>

#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <future>
#include <thread>

#include "drivers/plc/modbus_plc_server.hpp"
#include "protocols/plc_registers.hpp"
#include "sim/plc/plc_simulator.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/hostile_peer.hpp"
#include "tests/support/run_command.hpp"

using namespace std::chrono_literals;
using namespace thermocell;

namespace {

config::PlcConfig plc_config(std::vector<std::string> allowed = {"127.0.0.1"}) {
  config::PlcConfig c;
  c.mode = config::DeviceMode::Simulated;
  c.listen = {"127.0.0.1", 0};
  c.allowed_clients = std::move(allowed);
  c.heartbeat_timeout_ms = 200;
  return c;
}

// The server on its event loop, configured and activated.
class Server {
 public:
  explicit Server(config::PlcConfig config) : server_(loop_.io(), std::move(config), clock_) {
    server_.set_command_handler([this](const drivers::PlcRequest& r) {
      ++commands;
      last_command = r.command;
      return r.command == PackMlCommand::Start && !server_.interlocks().all_ok() ? drivers::CommandResult::BlockedByInterlock
                                                                                  : drivers::CommandResult::Accepted;
    });
    // On the loop; `fault` is written before `faulted` is set, and read only after.
    server_.set_fault_handler([this](const Fault& e) {
      if (faulted) return;
      fault = e;
      faulted = true;
    });
    REQUIRE(loop_.call<drivers::Done>([&](auto done) { server_.configure(clock_.now() + 1s, done); }).ok());
    REQUIRE(loop_.call<drivers::Done>([&](auto done) { server_.activate(clock_.now() + 1s, done); }).ok());
  }
  ~Server() { loop_.stop(); }
  std::uint16_t port() const { return server_.port(); }
  void publish(const drivers::CellStatus& s) {
    loop_.run([&] { server_.publish(s); });
  }
  drivers::ModbusPlcServer& raw() { return server_; }
  std::uint64_t refused_connections() { return loop_.get([&] { return server_.refused_connections(); }); }

  std::atomic<int> commands{0};
  std::atomic<PackMlCommand> last_command{PackMlCommand::None};
  std::atomic<bool> faulted{false};
  Fault fault;

 private:
  SteadyClock clock_;
  test::EventLoop loop_;
  drivers::ModbusPlcServer server_;
};

class Plc {
 public:
  explicit Plc(std::uint16_t port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    modbus_set_response_timeout(ctx_, 1, 0);
    connected_ = modbus_connect(ctx_) == 0;
  }
  ~Plc() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  bool connected() const { return connected_; }
  int command(PackMlCommand c, std::uint16_t sequence) {
    const std::uint16_t words[2] = {static_cast<std::uint16_t>(c), sequence};
    return modbus_write_registers(ctx_, 1, 2, words);
  }
  int write(int address, std::uint16_t value) { return modbus_write_register(ctx_, address, value); }
  plc::StatusBlock status() {
    std::array<std::uint16_t, plc::kStatusBlockSize> words{};
    REQUIRE(modbus_read_registers(ctx_, plc::kStatusBlockStart, plc::kStatusBlockSize, words.data()) == plc::kStatusBlockSize);
    return plc::decode_status_block(words);
  }
  modbus_t* raw() { return ctx_; }

 private:
  modbus_t* ctx_;
  bool connected_ = false;
};

}  // namespace

TEST_CASE("PLC server: a command runs once per sequence number and is acknowledged", "[drivers][plc]") {
  Server server(plc_config());
  Plc plc(server.port());
  REQUIRE(plc.connected());
  REQUIRE(plc.write(5, 0x3) == 1);  // door closed, safety circuit OK
  REQUIRE(plc.command(PackMlCommand::Reset, 41) == 2);
  CHECK(server.commands == 1);
  CHECK(server.last_command == PackMlCommand::Reset);
  auto status = plc.status();
  CHECK(status.acknowledged_sequence == 41);
  CHECK(status.command_result == plc::CommandResult::Accepted);
  // The same request again (a PLC retry): acknowledged, not executed twice.
  REQUIRE(plc.command(PackMlCommand::Reset, 41) == 2);
  CHECK(server.commands == 1);
  REQUIRE(plc.command(PackMlCommand::Start, 42) == 2);
  CHECK(server.commands == 2);
  CHECK(plc.status().acknowledged_sequence == 42);
}

TEST_CASE("PLC server: interlocks block Start, unknown commands are answered as such", "[drivers][plc]") {
  Server server(plc_config());
  Plc plc(server.port());
  REQUIRE(plc.write(5, 0x1) == 1);  // door closed, safety circuit open
  REQUIRE(plc.command(PackMlCommand::Start, 7) == 2);
  CHECK(plc.status().command_result == plc::CommandResult::BlockedByInterlock);
  CHECK_FALSE(server.raw().interlocks().safety_circuit_ok);
  REQUIRE(plc.command(static_cast<PackMlCommand>(77), 8) == 2);
  CHECK(plc.status().command_result == plc::CommandResult::Unknown);
  CHECK(server.commands == 1);  // the unknown one never reached the sequencer
  // thermocell's own Resume, beyond PackML's numbers, does reach it.
  REQUIRE(plc.command(PackMlCommand::Resume, 9) == 2);
  CHECK(server.commands == 2);
  CHECK(server.last_command == PackMlCommand::Resume);
}

TEST_CASE("PLC server: the status block is read-only and shows what thermocell publishes", "[drivers][plc]") {
  Server server(plc_config());
  Plc plc(server.port());
  drivers::CellStatus status;
  status.state = PackMlState::Execute;
  status.current_field = 12;
  status.total_fields = 30;
  server.publish(status);
  const auto seen = plc.status();
  CHECK(seen.state == PackMlState::Execute);
  CHECK(seen.current_field == 12);
  CHECK(seen.heartbeat == 1);
  server.publish(status);
  CHECK(plc.status().heartbeat == 2);
  CHECK(plc.write(plc::kStatusBlockStart + 1, 4) == -1);
  CHECK(errno == EMBXILADD);
  CHECK(plc.write(50, 1) == -1);  // the gap between the blocks
  CHECK(errno == EMBXILADD);
  std::uint16_t coil_words[1];
  CHECK(modbus_read_input_registers(plc.raw(), 0, 1, coil_words) == -1);
  CHECK(errno == EMBXILFUN);
}

TEST_CASE("PLC server: clients outside the allow-list are refused", "[drivers][plc]") {
  Server server(plc_config({"127.0.0.2"}));
  Plc plc(server.port());
  std::uint16_t words[1];
  // The TCP connection is accepted and closed at once; no request gets an answer.
  CHECK((!plc.connected() || modbus_read_registers(plc.raw(), 0, 1, words) == -1));
  for (int i = 0; i < 100 && server.refused_connections() == 0; ++i) std::this_thread::sleep_for(5ms);
  CHECK(server.refused_connections() == 1);
}

TEST_CASE("PLC server: a stale PLC heartbeat is a fault", "[drivers][plc]") {
  Server server(plc_config());
  Plc plc(server.port());
  for (std::uint16_t beat = 1; beat <= 6; ++beat) {
    REQUIRE(plc.write(0, beat) == 1);
    std::this_thread::sleep_for(50ms);
  }
  CHECK_FALSE(server.faulted);
  std::this_thread::sleep_for(400ms);  // silence: 200 ms timeout
  REQUIRE(server.faulted);
  CHECK(server.fault.status == FaultStatus::Timeout);
  CHECK_THAT(server.fault.detail, Catch::StartsWith("the PLC heartbeat (register 0) has not changed for"));
}

// The verdict alone, on a manual time line: the daemon's own loop held up is not
// the PLC gone silent (the sanitizer CI aborted a job so, right after a field's
// files were written), and a PLC silent through repeated hold-ups is still caught.
TEST_CASE("PLC heartbeat: a check the loop held up is no verdict, the next one is", "[drivers][plc]") {
  using T = Clock::time_point;
  drivers::HeartbeatWatch watch(200ms);
  watch.start(T{});
  CHECK_FALSE(watch.check(T{50ms}));
  watch.beat(T{60ms});
  CHECK_FALSE(watch.check(T{100ms}));
  // The loop held up for 400 ms; the beat waiting in the socket is read next.
  CHECK_FALSE(watch.check(T{500ms}));
  watch.beat(T{501ms});
  CHECK_FALSE(watch.check(T{550ms}));
  // Silent from here: the next check on time is the verdict.
  CHECK_FALSE(watch.check(T{600ms}));
  CHECK_FALSE(watch.check(T{650ms}));
  const auto stale = watch.check(T{750ms});
  REQUIRE(stale);
  CHECK(*stale == 249ms);
  // Held up at every check, silent: passed over once, caught the time after.
  watch.start(T{1000ms});
  CHECK_FALSE(watch.check(T{1400ms}));
  const auto again = watch.check(T{1800ms});
  REQUIRE(again);
  CHECK(*again == 800ms);
}

TEST_CASE("PLC server: several clients at once", "[drivers][plc]") {
  Server server(plc_config());
  Plc first(server.port());
  Plc second(server.port());
  REQUIRE(first.command(PackMlCommand::Reset, 1) == 2);
  CHECK(second.status().acknowledged_sequence == 1);
  REQUIRE(second.command(PackMlCommand::Start, 2) == 2);
  CHECK(first.status().acknowledged_sequence == 2);
  CHECK(server.commands == 2);
}

TEST_CASE("PLC server against the PLC simulator: handshake, interlocks, heartbeat", "[drivers][plc][sim]") {
  Server server(plc_config());
  sim::PlcSimulator plc("127.0.0.1", server.port(), 50ms);
  plc.connect();
  plc.start_heartbeat();
  plc.set_plan(1);
  plc.set_interlocks(true, false);
  auto answer = plc.command(PackMlCommand::Start);
  REQUIRE(answer.acknowledged);
  CHECK(answer.result == plc::CommandResult::BlockedByInterlock);
  plc.set_interlocks(true, true);
  answer = plc.command(PackMlCommand::Start);
  REQUIRE(answer.acknowledged);
  CHECK(answer.result == plc::CommandResult::Accepted);
  CHECK(server.commands == 2);
  std::this_thread::sleep_for(400ms);
  CHECK_FALSE(server.faulted);  // the heartbeat keeps coming
  plc.stop_heartbeat();
  std::this_thread::sleep_for(400ms);
  CHECK(server.faulted);
}

namespace {

using Command = test::CommandRun;

Command run(const std::string& command) { return test::run_command(command); }

Command mbpoll(const std::string& arguments) { return run("mbpoll -m tcp -a 1 -0 -1 -o 1 " + arguments); }

}  // namespace

TEST_CASE("PLC server against mbpoll, an independent Modbus client", "[drivers][plc][mbpoll]") {
  Server server(plc_config());
  const std::string at = " -p " + std::to_string(server.port()) + " 127.0.0.1";
  // Interlocks, then Reset with sequence 9 in one write of registers 1-2.
  Command c = mbpoll("-r 5" + at + " 3");
  INFO(c.out);
  REQUIRE(c.exit_code == 0);
  c = mbpoll("-r 1" + at + " 1 9");
  INFO(c.out);
  REQUIRE(c.exit_code == 0);
  CHECK(server.commands == 1);
  CHECK(server.last_command == PackMlCommand::Reset);
  c = mbpoll("-r 102 -c 2" + at);
  INFO(c.out);
  REQUIRE(c.exit_code == 0);
  CHECK_THAT(c.out, Catch::Contains("[102]: \t9") && Catch::Contains("[103]: \t1"));
  // The status block is read-only: mbpoll reports the exception.
  c = mbpoll("-r 101" + at + " 6");
  INFO(c.out);
  CHECK(c.exit_code != 0);
  CHECK_THAT(c.out, Catch::Contains("Illegal data address"));
}

TEST_CASE("thermocell-sim plc sends a command and reports the answer", "[drivers][plc][cli]") {
  Server server(plc_config());
  const std::string sim = std::string(THERMOCELL_SIM_BINARY) + " plc --port " + std::to_string(server.port());
  Command c = run(sim + " start --plan 1");
  INFO(c.out);
  CHECK(c.exit_code == 0);
  CHECK_THAT(c.out, Catch::Contains("\"result\": \"accepted\""));
  CHECK(server.last_command == PackMlCommand::Start);
  c = run(sim + " start --safety-open");
  INFO(c.out);
  CHECK(c.exit_code == 3);
  CHECK_THAT(c.out, Catch::Contains("\"result\": \"blocked by interlock\""));
  c = run(std::string(THERMOCELL_SIM_BINARY) + " plc status --port 1");
  CHECK(c.exit_code == 2);
  CHECK_THAT(c.out, Catch::Contains("cannot connect to 127.0.0.1:1"));
}

namespace {

// A plain TCP client on loopback, for peers no Modbus library would be.
int raw_connect(std::uint16_t port) { return test::tcp_connect(port); }

// 0 when the server closed the connection, -1 on the receive timeout, else bytes read.
ssize_t raw_read(int fd, std::uint8_t* buffer, std::size_t size) { return ::recv(fd, buffer, size, 0); }

}  // namespace

TEST_CASE("PLC server: a peer sending one byte every 400 ms neither stalls the others nor stays", "[drivers][plc]") {
  Server server(plc_config());
  const int slow = raw_connect(server.port());
  // A read request of register 0, trickled: it never completes in time.
  const std::uint8_t request[12] = {0, 1, 0, 0, 0, 6, 0xFF, 3, 0, 0, 0, 1};
  std::atomic<bool> trickling{true};
  std::thread trickle([&] {
    for (std::size_t i = 0; i < 8 && trickling; ++i) {
      ::send(slow, request + i, 1, MSG_NOSIGNAL);
      std::this_thread::sleep_for(400ms);
    }
  });
  Plc plc(server.port());
  REQUIRE(plc.connected());
  for (int i = 0; i < 10; ++i) {
    INFO("request " << i << " of the PLC while the slow peer trickles");
    REQUIRE(plc.write(5, 0x3) == 1);
    std::this_thread::sleep_for(100ms);
  }
  trickling = false;
  trickle.join();
  // The server gave up on the incomplete request (2 s) and closed the connection.
  std::uint8_t answer[64];
  CHECK(raw_read(slow, answer, sizeof answer) == 0);
  ::close(slow);
}

TEST_CASE("PLC server: a write whose quantity and byte count disagree is refused and changes nothing", "[drivers][plc]") {
  Server server(plc_config());
  Plc plc(server.port());
  REQUIRE(plc.write(5, 0x3) == 1);
  const int fd = raw_connect(server.port());
  // Function 16 at register 1, quantity 2, byte count 2 (it must be 4), one word: Start.
  const std::uint8_t bad[15] = {0, 7, 0, 0, 0, 9, 0xFF, 0x10, 0, 1, 0, 2, 2, 0, 2};
  REQUIRE(::send(fd, bad, sizeof bad, MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof bad));
  std::uint8_t answer[64];
  const ssize_t n = raw_read(fd, answer, sizeof answer);
  REQUIRE(n == 9);
  CHECK(answer[7] == 0x90);  // the exception of function 16
  CHECK(answer[8] == 3);     // illegal data value
  CHECK(server.commands == 0);
  ::close(fd);
}

TEST_CASE("PLC server: sessions beyond the cap are refused, the open ones keep being served", "[drivers][plc]") {
  Server server(plc_config());
  std::vector<int> open;
  for (std::size_t i = 0; i < drivers::ModbusPlcServer::kMaxSessions; ++i) open.push_back(raw_connect(server.port()));
  const int one_more = raw_connect(server.port());
  std::uint8_t answer[64];
  CHECK(raw_read(one_more, answer, sizeof answer) == 0);  // closed at once
  ::close(one_more);
  CHECK(server.refused_connections() == 1);
  const std::uint8_t request[12] = {0, 1, 0, 0, 0, 6, 0xFF, 3, 0, 100, 0, 1};
  REQUIRE(::send(open.front(), request, sizeof request, MSG_NOSIGNAL) == 12);
  CHECK(raw_read(open.front(), answer, sizeof answer) == 11);  // one register read
  for (const int fd : open) ::close(fd);
}

TEST_CASE("PLC server: a storm of connections reset at once leaves it serving", "[drivers][plc]") {
  Server server(plc_config());
  // Connected, then reset (SO_LINGER 0) before the server may have looked at the peer.
  test::reset_storm(server.port(), 10);
  Plc plc(server.port());
  REQUIRE(plc.connected());
  REQUIRE(plc.write(5, 0x3) == 1);
  CHECK(plc.status().state == PackMlState::Stopped);
}

TEST_CASE("PLC server: out of descriptors, the listener waits and serves once they are back", "[drivers][plc]") {
  Server server(plc_config());
  // No check runs while the descriptors are gone: a sanitizer's runtime needs one.
  test::DescriptorExhaustion exhaustion(1);  // one left: the client's own socket
  const std::size_t held = exhaustion.held();
  const int fd = test::tcp_connect(server.port(), nullptr, 500);
  const std::uint8_t request[12] = {0, 1, 0, 0, 0, 6, 0xFF, 3, 0, 100, 0, 1};
  const ssize_t sent = ::send(fd, request, sizeof request, MSG_NOSIGNAL);
  std::uint8_t answer[64];
  const ssize_t while_exhausted = raw_read(fd, answer, sizeof answer);
  exhaustion.release();
  REQUIRE(held > 0);
  REQUIRE(sent == 12);
  CHECK(while_exhausted == -1);  // in the backlog, not accepted
  const timeval wait{5, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof(wait));
  CHECK(raw_read(fd, answer, sizeof answer) == 11);  // one register read
  ::close(fd);
}
