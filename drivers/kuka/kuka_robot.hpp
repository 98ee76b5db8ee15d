#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include <array>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>

#include "core/asio_clock.hpp"
#include "config/cell.hpp"
#include "drivers/kuka/rsi_server.hpp"
#include "drivers/link/request_queue.hpp"
#include "drivers/link/tcp_link.hpp"
#include "core/logging.hpp"
#include "drivers/robot.hpp"
#include "protocols/kuka_eki.hpp"

// The KUKA robot: commands over EthernetKRL (XML over TCP, the KRL program of
// drivers/kuka/krc) on the Asio event loop, the live pose over RSI on its own
// thread (RsiServer). Every command carries a sequence number and a deadline; the
// EKI link (drivers/link) reconnects with a doubling backoff; a command that loses its link fails with
// Disconnected and is never sent again by the driver (the sequencer decides), so a
// reconnect cannot repeat a move.
namespace thermocell::drivers::kuka {

struct KukaRobotStatistics {
  RsiStatistics rsi;
  std::uint64_t eki_connections = 0;
  std::uint64_t eki_link_drops = 0;
  std::uint64_t eki_refused_peers = 0;  // server role: connections from another address than the robot's
  std::uint64_t heartbeat_timeouts = 0;
  std::uint64_t stale_answers = 0;  // answers to commands no longer pending (after a timeout or stop)
  std::uint64_t protocol_errors = 0;
  std::uint64_t moves_sent = 0;
  std::uint64_t moves_done = 0;
  double last_move_round_trip_s = 0;  // send to Accepted, real time
};

// Lives on one event loop: call it from the loop's thread and destroy it only after
// the loop has stopped.
class KukaRobot final : public Robot {
 public:
  KukaRobot(boost::asio::io_context& io, config::RobotLinkConfig link, config::RealtimeConfig realtime, const Clock& clock);
  ~KukaRobot() override;

  std::string_view name() const override { return "robot"; }

  void move(const MoveCommand& command, Deadline deadline, Completion<MoveDone> done) override;
  void stop(Deadline deadline, Completion<> done) override;
  std::optional<PoseSample> latest_pose() const override;
  void mark_standstill_reference() override { rsi_.mark_standstill(); }
  StandstillReport standstill_report() const override;

  KukaRobotStatistics statistics() const;
  std::optional<eki::RobotState> robot_state() const { return robot_state_; }
  RsiServer& rsi() { return rsi_; }
  // The EKI port we listen on in the server role (port 0 in the configuration: the system picks).
  std::uint16_t eki_listen_port() const { return link_.listen_port(); }

 protected:
  // Starts RSI, opens the EKI link and waits for the robot's first state message.
  void on_configure(Deadline deadline, Completion<> done) override;
  // Needs the RSI stream flowing, drives on, the program running and no E-stop.
  void on_activate(Deadline deadline, Completion<> done) override;
  void on_deactivate(Deadline deadline, Completion<> done) override;
  // Stops the robot if the link allows, cancels every pending move, zero correction.
  void on_make_safe(Deadline deadline, Completion<> done) override;

 private:
  // A move or a stop waiting for the robot's answer. Its sequence number is the
  // queue's id, set when it is sent.
  struct Pending {
    std::variant<eki::MoveCommand, eki::StopCommand> command;
    Completion<MoveDone> move_done;
    Completion<> stop_done;
    std::string log_line;  // a move's, with the sequence number added when sent
    std::uint32_t sequence = 0;
    std::chrono::steady_clock::time_point sent_real;
    bool accepted = false;

    bool is_move() const { return std::holds_alternative<eki::MoveCommand>(command); }
    std::string what() const { return std::string(is_move() ? "move" : "stop") + " (seq " + std::to_string(sequence) + ")"; }
    void end(const Fault& e) { is_move() ? move_done(e) : stop_done(e); }
    void fail(const Fault& e) { end({e.source, e.status, what() + ": " + e.detail}); }
  };

  void open_link();
  void on_connected();
  void on_data(std::string_view bytes);
  void send(std::string message);
  void link_lost(const std::string& why);
  void heartbeat();
  void log_foreign_rsi();  // rate-limited: a stranger can send as fast as it likes
  void watch_rsi();
  void on_message(const eki::RobotMessage& message);
  Result<> send_pending(std::uint32_t sequence, Pending& p);
  void complete(std::uint32_t sequence, const Fault* error, const eki::InPosition* in_position);
  void fail_pending(FaultStatus status, const std::string& why, bool moves_only);
  void expired(Pending p);
  std::size_t moves_in_flight() const;
  Clock::time_point move_deadline(const MoveCommand& command) const;
  void fault(const Fault& error);
  Fault error(FaultStatus status, std::string detail) const { return {FaultSource::Robot, status, std::move(detail)}; }

  boost::asio::io_context& io_;
  config::RobotLinkConfig link_config_;
  const Clock& clock_;
  RsiServer rsi_;

  // EKI link. Connect, heartbeat and backoff run in real time (the link's clock
  // policy, drivers/link/tcp_link.hpp). Command deadlines run on the injected
  // clock, like the motion they wait for.
  TcpLink link_;
  eki::Framer framer_;
  boost::asio::steady_timer heartbeat_timer_;
  logging::Throttle foreign_rsi_log_;
  std::uint64_t foreign_rsi_logged_ = 0;
  boost::asio::steady_timer rsi_watch_timer_;
  int unanswered_heartbeats_ = 0;  // state queries sent since the last readable message
  std::function<void()> on_first_state_;  // configure's completion, waiting for the first <State>

  RequestQueue<Pending> pending_;
  std::optional<eki::RobotState> robot_state_;
  std::optional<eki::InPosition> last_in_position_;
  bool rsi_was_sending_ = false;
  KukaRobotStatistics stats_;
};

}  // namespace thermocell::drivers::kuka
