#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

#include <list>
#include <memory>
#include <optional>

#include "core/acceptor.hpp"
#include "core/asio_clock.hpp"
#include "core/logging.hpp"
#include "config/cell.hpp"
#include "drivers/plc_link.hpp"
#include "protocols/modbus.hpp"

// thermocell's Modbus TCP server for the cell PLC (register map: REGISTER_MAP.md
// beside this file). Asio accepts and waits for requests; libmodbus parses each
// request and builds the reply from the register table. Only clients in the
// allow-list are served; writes to the status block are answered with exception
// 2; a command executes once per new sequence number.
namespace thermocell::drivers {

// Judges the PLC heartbeat's age at each of the server loop's checks. A check that
// comes more than half the timeout after the one before means the loop itself was
// held up (a long handler, a loaded host), and the PLC's writes may still wait in
// the socket behind it: that check is no verdict, the next one is. One check is
// passed over so, never two in a row, so a loop held up again and again still
// notices a silent PLC.
class HeartbeatWatch {
 public:
  explicit HeartbeatWatch(Clock::duration timeout) : timeout_(timeout) {}
  void start(Clock::time_point now);
  void beat(Clock::time_point now) { changed_at_ = now; }
  // The heartbeat's age if it is stale at `now`; the next report comes a timeout
  // later.
  std::optional<Clock::duration> check(Clock::time_point now);

 private:
  Clock::duration timeout_;
  Clock::time_point changed_at_{};
  Clock::time_point last_check_{};
  bool passed_over_ = false;
};

// Lives on one event loop: call it from the loop's thread, and destroy it only
// after that loop has stopped.
class ModbusPlcServer final : public PlcLink {
 public:
  ModbusPlcServer(boost::asio::io_context& io, config::PlcConfig config, const Clock& clock);
  ~ModbusPlcServer() override;

  std::string_view name() const override { return "plc"; }

  void set_command_handler(std::function<CommandResult(const PlcRequest&)> handler) override { on_command_ = std::move(handler); }
  void publish(const CellStatus& status) override;
  Interlocks interlocks() const override;
  bool heartbeat_stale() const override { return heartbeat_stale_; }

  std::uint16_t port() const { return bound_port_; }
  std::size_t clients() const { return sessions_.size(); }
  std::uint64_t refused_connections() const { return acceptor_.refused(); }

  // A request is one TCP segment from a PLC; one left incomplete this long is a
  // stalled or hostile peer. A session silent this long is a peer gone half-open
  // (a PLC polls every cycle).
  static constexpr std::chrono::seconds kPartialRequestTimeout{2};
  static constexpr std::chrono::seconds kIdleTimeout{60};
  // Several clients (the PLC, an HMI, a diagnostic tool), never unbounded.
  static constexpr std::size_t kMaxSessions = 8;

 protected:
  // Binds the listening socket.
  void on_configure(Deadline deadline, Completion<> done) override;
  // Starts watching the PLC heartbeat: stale for heartbeat_timeout_ms is a fault.
  void on_activate(Deadline deadline, Completion<> done) override;
  void on_deactivate(Deadline deadline, Completion<> done) override;
  // The server keeps answering (the PLC must see the Aborted state); nothing to switch off.
  void on_make_safe(Deadline deadline, Completion<> done) override;

 private:
  // The loop never waits on one client: a session's bytes are read as they come
  // and framed here; a request is served once it is whole.
  struct Session {
    explicit Session(boost::asio::ip::tcp::socket s) : socket(std::move(s)) {}
    boost::asio::ip::tcp::socket socket;
    modbus::AduFramer framer;
    std::chrono::steady_clock::time_point last_bytes = std::chrono::steady_clock::now();
    std::optional<std::chrono::steady_clock::time_point> partial_since;  // an incomplete request waits
  };
  void wait(std::list<Session>::iterator session);
  void handle(std::list<Session>::iterator session);
  // Answers one whole request; false when the session must end.
  bool serve(Session& session, const modbus::Adu& request);
  void close_session(std::list<Session>::iterator session, const std::string& why);
  void sweep_sessions();
  void after_write();
  void watch_heartbeat();
  void write_status();

  boost::asio::io_context& io_;
  config::PlcConfig config_;
  const Clock& clock_;
  bool watching_ = false;  // the heartbeat, between activate and deactivate
  std::function<CommandResult(const PlcRequest&)> on_command_;

  void* modbus_ = nullptr;   // modbus_t, parsing and replies only
  void* mapping_ = nullptr;  // modbus_mapping_t: registers 0-109
  Acceptor<boost::asio::ip::tcp> acceptor_;
  std::list<Session> sessions_;
  std::uint16_t bound_port_ = 0;

  CellStatus status_;
  bool have_sequence_ = false;
  std::uint16_t last_sequence_ = 0;
  std::uint16_t last_heartbeat_ = 0;
  HeartbeatWatch heartbeat_;
  bool heartbeat_stale_ = false;
  AsioTimer heartbeat_timer_;
};

}  // namespace thermocell::drivers
