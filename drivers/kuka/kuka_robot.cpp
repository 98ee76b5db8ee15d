#include "drivers/kuka/kuka_robot.hpp"

#include <boost/asio/ip/address.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "config/asio_listen.hpp"
#include "core/logging.hpp"
#include "reconstruction/frames.hpp"

namespace thermocell::drivers::kuka {
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

namespace {

// Error codes of the KRL program (drivers/kuka/krc/README.md) in the sequencer's vocabulary.
FaultStatus status_of_robot_error(int code) {
  switch (code) {
    case 1: return FaultStatus::SafetyStop;   // E-stop or safety stop
    case 2: return FaultStatus::Cancelled;    // cancelled by our Stop
    case 3: return FaultStatus::DeviceFault;  // RSI or program fault
    default: return FaultStatus::Refused;     // the KRC refused the move (limits, unreachable)
  }
}

eki::Frame to_frame(const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  return {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg};
}

Rigid3d from_frame(const eki::Frame& f) { return from_kuka({f.x, f.y, f.z, f.a, f.b, f.c}); }

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace

KukaRobot::KukaRobot(asio::io_context& io, config::RobotLinkConfig link, config::RealtimeConfig realtime, const Clock& clock)
    : io_(io),
      link_(link),
      clock_(clock),
      rsi_(link, realtime, clock),
      connect_timer_(io),
      reconnect_timer_(io),
      heartbeat_timer_(io),
      rsi_watch_timer_(io) {}

KukaRobot::~KukaRobot() {
  want_link_ = false;
  ++generation_;
  rsi_.stop();
}

void KukaRobot::fault(const Fault& e) {
  logging::get("robot")->error("{}; the sequencer will abort and keep the robot stopped", e.to_string());
  if (on_fault_) on_fault_(e);
}

std::uint16_t KukaRobot::eki_listen_port() const {
  boost::system::error_code ec;
  return acceptor_ ? acceptor_->local_endpoint(ec).port() : 0;
}

// ---- lifecycle ----

void KukaRobot::configure(Deadline deadline, Completion<> done) {
  if (state_ == LifecycleState::Active) {
    done(error(FaultStatus::InvalidState, "configure while active; deactivate first"));
    return;
  }
  try {
    rsi_.start();
  } catch (const FaultException& e) {
    state_ = LifecycleState::Error;
    done(e.fault());
    return;
  }
  auto timer = std::make_shared<AsioTimer>(io_);
  auto once = std::make_shared<Completion<>>(std::move(done));
  on_first_state_ = [this, timer, once] {
    timer->cancel();
    state_ = LifecycleState::Inactive;
    if (*once) std::exchange(*once, nullptr)(Done{});
  };
  timer->expires_at(deadline);
  timer->async_wait([this, once](const boost::system::error_code& ec) {
    if (ec || !*once) return;
    on_first_state_ = nullptr;
    state_ = LifecycleState::Error;
    std::exchange(*once, nullptr)(error(FaultStatus::Timeout, "no EKI state message from the robot at " + link_.eki.to_string() +
                                                                   " before the deadline; is the KRL program running?"));
  });
  if (socket_) {
    send(eki::encode(eki::StateQuery{next_sequence_++}));  // the answer completes configure
    return;
  }
  // Not connected: open the link, unless a reconnection is already under way.
  if (!want_link_) open_link();
}

void KukaRobot::activate(Deadline deadline, Completion<> done) {
  if (state_ != LifecycleState::Inactive) {
    done(error(FaultStatus::InvalidState, std::string("activate in state ") + std::string(to_string(state_))));
    return;
  }
  if (!robot_state_ || robot_state_->emergency_stop) {
    done(error(FaultStatus::SafetyStop, "the robot reports an emergency stop"));
    return;
  }
  if (!robot_state_->drives_on || !robot_state_->program_running) {
    done(error(FaultStatus::Refused, "drives off or the KRL program is not running"));
    return;
  }
  // Wait for the RSI stream: the pose must be live before anything moves.
  auto timer = std::make_shared<AsioTimer>(io_);
  auto poll = std::make_shared<std::function<void()>>();
  *poll = [this, timer, poll, deadline, done = std::move(done)]() mutable {
    if (rsi_.robot_sending()) {
      rsi_.set_correction({});
      rsi_.request_stop(false);
      rsi_was_sending_ = true;
      state_ = LifecycleState::Active;
      watch_rsi();
      done(Done{});
      *poll = nullptr;
      return;
    }
    if (clock_.now() >= deadline) {
      done(error(FaultStatus::Timeout, "no RSI packet from the robot on " + link_.rsi.to_string() +
                                            " before the deadline; check the RSI context and IP_NUMBER/PORT"));
      *poll = nullptr;
      return;
    }
    timer->expires_after(std::chrono::milliseconds(2));
    timer->async_wait([poll](const boost::system::error_code& ec) {
      if (!ec && *poll) (*poll)();
    });
  };
  (*poll)();
}

void KukaRobot::deactivate(Deadline, Completion<> done) {
  if (state_ == LifecycleState::Active) state_ = LifecycleState::Inactive;
  rsi_watch_timer_.cancel();
  done(Done{});
}

void KukaRobot::make_safe(Deadline deadline, Completion<> done) {
  rsi_.set_correction({});
  if (state_ == LifecycleState::Active) state_ = LifecycleState::Inactive;
  if (!socket_) {
    fail_pending(FaultStatus::Cancelled, "made safe", false);
    done(error(FaultStatus::Disconnected, "no EKI link: cannot command a stop; the KRL program brakes on link loss"));
    return;
  }
  stop(deadline, std::move(done));
}

// ---- commands ----

std::size_t KukaRobot::moves_in_flight() const {
  return static_cast<std::size_t>(
      std::count_if(pending_.begin(), pending_.end(), [](const auto& p) { return p.second.kind == Pending::Kind::Move; }));
}

Clock::time_point KukaRobot::move_deadline(const MoveCommand& command) const {
  // Distance from where the robot is (RSI), or was (last in position); unknown: 2 m.
  double distance = 2000, angle_deg = 180;
  if (const auto pose = latest_pose()) {
    distance = (command.base_from_tool_target.translation() - pose->base_from_tool.translation()).norm();
    angle_deg = rotation_angle_between(command.base_from_tool_target, pose->base_from_tool) * 180 / std::numbers::pi;
  }
  const double fraction = std::clamp(command.speed_pct, 0.1, 100.0) / 100;
  const double travel = std::max(distance / (link_.speed_at_100pct_mm_s * fraction),
                                 angle_deg / (link_.rotation_at_100pct_deg_s * fraction));
  return clock_.now() + seconds(travel + link_.move_deadline_margin_s);
}

void KukaRobot::move(const MoveCommand& command, Deadline deadline, Completion<MoveDone> done) {
  if (state_ != LifecycleState::Active) {
    done(error(FaultStatus::InvalidState, std::string("move in state ") + std::string(to_string(state_))));
    return;
  }
  if (!socket_) {
    done(error(FaultStatus::Disconnected, "no EKI link to " + link_.eki.to_string()));
    return;
  }
  if (moves_in_flight() >= static_cast<std::size_t>(link_.eki_max_in_flight)) {
    done(error(FaultStatus::InvalidState,
               "a move is already in flight (limit " + std::to_string(link_.eki_max_in_flight) + ", eki.max_in_flight)"));
    return;
  }
  eki::MoveCommand m;
  m.sequence = next_sequence_++;
  m.motion = command.motion == config::RobotMotion::Kind::Lin ? eki::MoveCommand::Motion::Lin : eki::MoveCommand::Motion::Ptp;
  m.base = command.base_number;
  m.tool = command.tool_number;
  m.speed_pct = command.speed_pct;
  m.target = to_frame(command.base_from_tool_target);

  Pending p;
  p.kind = Pending::Kind::Move;
  p.move_done = std::move(done);
  p.sent_real = std::chrono::steady_clock::now();
  p.deadline = std::make_unique<AsioTimer>(io_);
  p.deadline->expires_at(std::min(deadline, move_deadline(command)));
  const std::uint32_t sequence = m.sequence;
  p.deadline->async_wait([this, sequence](const boost::system::error_code& ec) {
    if (!ec) expire(sequence);
  });
  pending_.emplace(sequence, std::move(p));
  ++stats_.moves_sent;
  logging::get("robot")->info("field {}: {} to X {:.2f} Y {:.2f} Z {:.2f} A {:.3f} B {:.3f} C {:.3f} (seq {}, {} %)",
                              command.field_id, m.motion == eki::MoveCommand::Motion::Lin ? "LIN" : "PTP", m.target.x,
                              m.target.y, m.target.z, m.target.a, m.target.b, m.target.c, sequence, m.speed_pct);
  send(eki::encode(m));
}

void KukaRobot::stop(Deadline deadline, Completion<> done) {
  // Moves still pending are cancelled now: whatever the robot answers, nothing waits on them.
  fail_pending(FaultStatus::Cancelled, "stopped by thermocell", true);
  if (!socket_) {
    done(error(FaultStatus::Disconnected, "no EKI link: cannot command a stop; the KRL program brakes on link loss"));
    return;
  }
  const eki::StopCommand s{next_sequence_++};
  Pending p;
  p.kind = Pending::Kind::Stop;
  p.stop_done = std::move(done);
  p.sent_real = std::chrono::steady_clock::now();
  p.deadline = std::make_unique<AsioTimer>(io_);
  p.deadline->expires_at(deadline);
  p.deadline->async_wait([this, sequence = s.sequence](const boost::system::error_code& ec) {
    if (!ec) expire(sequence);
  });
  pending_.emplace(s.sequence, std::move(p));
  send(eki::encode(s));
}

void KukaRobot::expire(std::uint32_t sequence) {
  const auto it = pending_.find(sequence);
  if (it == pending_.end()) return;
  const bool was_move = it->second.kind == Pending::Kind::Move;
  const Fault e = error(FaultStatus::Timeout, was_move ? "move (seq " + std::to_string(sequence) +
                                                                    ") not in position before its deadline; stopping the robot"
                                                              : "stop (seq " + std::to_string(sequence) + ") not confirmed before its deadline");
  complete(sequence, &e, nullptr);
  // Never leave the robot moving on a command we gave up on.
  if (was_move && socket_) {
    stop(clock_.now() + std::chrono::seconds(5), [](Result<> r) {
      if (!r) logging::get("robot")->error("stop after a move timeout: {}", r.error().to_string());
    });
  }
}

void KukaRobot::complete(std::uint32_t sequence, const Fault* e, const eki::InPosition* in_position) {
  const auto it = pending_.find(sequence);
  if (it == pending_.end()) {
    ++stats_.stale_answers;
    return;
  }
  Pending p = std::move(it->second);
  pending_.erase(it);
  p.deadline->cancel();
  if (p.kind == Pending::Kind::Stop) {
    if (e != nullptr) {
      p.stop_done(*e);
    } else {
      p.stop_done(Done{});
    }
    return;
  }
  if (e != nullptr) {
    p.move_done(*e);
    return;
  }
  MoveDone d;
  d.base_from_tool_actual = from_frame(in_position->actual);
  d.axes_deg = in_position->axes;
  d.in_position_at = clock_.now();
  ++stats_.moves_done;
  p.move_done(d);
}

void KukaRobot::fail_pending(FaultStatus status, const std::string& why, bool moves_only) {
  std::vector<std::uint32_t> sequences;
  for (const auto& [sequence, p] : pending_) {
    if (!moves_only || p.kind == Pending::Kind::Move) sequences.push_back(sequence);
  }
  for (const std::uint32_t sequence : sequences) {
    const auto& p = pending_.at(sequence);
    const Fault e = error(status, std::string(p.kind == Pending::Kind::Move ? "move" : "stop") + " (seq " +
                                            std::to_string(sequence) + "): " + why);
    complete(sequence, &e, nullptr);
  }
}

// ---- answers ----

void KukaRobot::on_message(const eki::RobotMessage& message) {
  if (const auto* a = std::get_if<eki::Accepted>(&message)) {
    const auto it = pending_.find(a->sequence);
    if (it == pending_.end()) {
      ++stats_.stale_answers;
      return;
    }
    stats_.last_move_round_trip_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second.sent_real).count();
    if (it->second.kind == Pending::Kind::Stop) {
      complete(a->sequence, nullptr, nullptr);
    } else {
      it->second.accepted = true;
    }
  } else if (const auto* p = std::get_if<eki::InPosition>(&message)) {
    last_in_position_ = *p;
    complete(p->sequence, nullptr, p);
  } else if (const auto* r = std::get_if<eki::RobotError>(&message)) {
    const Fault e = error(status_of_robot_error(r->code), "robot error " + std::to_string(r->code) + ": " + r->text +
                                                                    " (seq " + std::to_string(r->sequence) + ")");
    complete(r->sequence, &e, nullptr);
  } else if (const auto* s = std::get_if<eki::RobotState>(&message)) {
    const bool was_stopped = robot_state_ && robot_state_->emergency_stop;
    const bool was_running = robot_state_ && robot_state_->program_running;
    robot_state_ = *s;
    if (on_first_state_) std::exchange(on_first_state_, nullptr)();
    if (state_ == LifecycleState::Active) {
      if (s->emergency_stop && !was_stopped) {
        state_ = LifecycleState::Error;
        fault(error(FaultStatus::SafetyStop, "the robot reports an emergency stop"));
      } else if (!s->program_running && was_running) {
        state_ = LifecycleState::Error;
        fault(error(FaultStatus::DeviceFault, "the KRL program stopped (drives " +
                                                   std::string(s->drives_on ? "on" : "off") + ")"));
      }
    }
  }
}

// ---- EKI link ----

void KukaRobot::open_link() {
  want_link_ = true;
  if (link_.eki_role == config::RobotLinkConfig::EkiRole::Server) {
    if (!acceptor_) {
      acceptor_.emplace(io_);
      const boost::system::error_code ec = listen_on(*acceptor_, link_.eki);
      if (ec) {
        acceptor_.reset();
        fault(error(FaultStatus::ConfigurationError, "cannot listen for EKI on " + link_.eki.to_string() + ": " + ec.message()));
        return;
      }
      logging::get("robot")->info("EKI: waiting for the robot on {}", link_.eki.to_string());
    }
    accept();
  } else {
    connect();
  }
}

void KukaRobot::close_link() {
  want_link_ = false;
  ++generation_;
  if (acceptor_) {
    boost::system::error_code ignored;
    acceptor_->close(ignored);
    acceptor_.reset();
  }
  if (socket_) {
    boost::system::error_code ignored;
    socket_->close(ignored);
    socket_.reset();
  }
}

void KukaRobot::connect() {
  const std::uint64_t generation = generation_;
  auto socket = std::make_shared<tcp::socket>(io_);
  const tcp::endpoint robot(asio::ip::make_address(link_.eki.host), link_.eki.port);
  connect_timer_.expires_after(std::chrono::milliseconds(link_.eki_connect_timeout_ms));
  connect_timer_.async_wait([socket](const boost::system::error_code& ec) {
    if (!ec) {
      boost::system::error_code ignored;
      socket->close(ignored);
    }
  });
  socket->async_connect(robot, [this, socket, generation](const boost::system::error_code& ec) {
    connect_timer_.cancel();
    if (generation != generation_ || !want_link_) return;
    if (ec) {
      logging::get("robot")->debug("EKI connect to {}: {}; retrying in {} ms", link_.eki.to_string(), ec.message(), backoff_.count());
      schedule_reconnect();
      return;
    }
    on_connected(std::move(*socket));
  });
}

void KukaRobot::accept() {
  // One accept is always outstanding while the link is wanted.
  if (accepting_ || !acceptor_) return;
  accepting_ = true;
  acceptor_->async_accept([this](const boost::system::error_code& ec, tcp::socket peer) {
    accepting_ = false;
    if (ec || !want_link_) return;
    // One robot: a new connection (the KRL program restarted) replaces the old one.
    if (socket_) link_lost("the robot opened a new EKI connection");
    on_connected(std::move(peer));
    accept();
  });
}

void KukaRobot::on_connected(tcp::socket socket) {
  socket.set_option(tcp::no_delay(true));
  socket_.emplace(std::move(socket));
  framer_ = eki::Framer("Robot");
  write_queue_.clear();
  backoff_ = std::chrono::milliseconds(100);
  ++stats_.eki_connections;
  last_message_real_ = std::chrono::steady_clock::now();
  logging::get("robot")->info("EKI link to {} up", link_.eki.to_string());
  read();
  heartbeat();
}

void KukaRobot::read() {
  const std::uint64_t generation = generation_;
  socket_->async_read_some(asio::buffer(read_buffer_), [this, generation](const boost::system::error_code& ec, std::size_t n) {
    if (generation != generation_ || !socket_) return;
    if (ec) {
      link_lost(ec == asio::error::eof ? "the robot closed the connection" : ec.message());
      return;
    }
    const auto out = framer_.feed(std::string_view(read_buffer_.data(), n));
    if (!out.error.empty()) {
      ++stats_.protocol_errors;
      logging::get("robot")->warn("EKI from {}: {}", link_.eki.to_string(), out.error);
    }
    for (const auto& text : out.messages) {
      const auto decoded = eki::decode_robot(text);
      if (!decoded.message) {
        ++stats_.protocol_errors;
        logging::get("robot")->warn("EKI from {}: {} in '{}'", link_.eki.to_string(), decoded.error, text.substr(0, 120));
        continue;
      }
      // Only a message we can read shows the KRC alive: one that answers nothing
      // but garbage is as dead as a silent one, and the heartbeat says so.
      last_message_real_ = std::chrono::steady_clock::now();
      on_message(*decoded.message);
      if (generation != generation_ || !socket_) return;
    }
    read();
  });
}

void KukaRobot::send(std::string message) {
  if (!socket_) return;
  write_queue_.push_back(std::move(message));
  if (write_queue_.size() == 1) write_next();
}

void KukaRobot::write_next() {
  const std::uint64_t generation = generation_;
  asio::async_write(*socket_, asio::buffer(write_queue_.front()),
                    [this, generation](const boost::system::error_code& ec, std::size_t) {
                      if (generation != generation_ || !socket_) return;
                      if (ec) {
                        link_lost("write failed: " + ec.message());
                        return;
                      }
                      write_queue_.pop_front();
                      if (!write_queue_.empty()) write_next();
                    });
}

void KukaRobot::link_lost(const std::string& why) {
  ++generation_;
  ++stats_.eki_link_drops;
  if (socket_) {
    boost::system::error_code ignored;
    socket_->close(ignored);
    socket_.reset();
  }
  write_queue_.clear();
  heartbeat_timer_.cancel();
  robot_state_.reset();
  const std::string detail = "EKI link to " + link_.eki.to_string() + " lost (" + why + ")";
  if (state_ == LifecycleState::Active) {
    state_ = LifecycleState::Error;
    fault(error(FaultStatus::Disconnected, detail));
  }
  // Not resent after a reconnect: the robot may have executed it; the sequencer decides.
  fail_pending(FaultStatus::Disconnected, detail + "; not resent", false);
  if (want_link_) {
    if (link_.eki_role == config::RobotLinkConfig::EkiRole::Server) {
      accept();
    } else {
      schedule_reconnect();
    }
  }
}

void KukaRobot::schedule_reconnect() {
  const std::uint64_t generation = generation_;
  reconnect_timer_.expires_after(backoff_);
  backoff_ = std::min(backoff_ * 2, std::chrono::milliseconds(5000));
  reconnect_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (!ec && generation == generation_ && want_link_ && !socket_) connect();
  });
}

void KukaRobot::heartbeat() {
  // A state query every heartbeat; no readable message for three heartbeats: the link is
  // dead even if TCP has not noticed (a pulled cable, a KRC that froze or talks garbage).
  const std::uint64_t generation = generation_;
  const auto period = std::chrono::milliseconds(link_.eki_heartbeat_ms);
  if (std::chrono::steady_clock::now() - last_message_real_ > 3 * period) {
    ++stats_.heartbeat_timeouts;
    link_lost("no readable message for " + std::to_string(3 * link_.eki_heartbeat_ms) + " ms");
    return;
  }
  send(eki::encode(eki::StateQuery{next_sequence_++}));
  heartbeat_timer_.expires_after(period);
  heartbeat_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (!ec && generation == generation_ && socket_) heartbeat();
  });
}

void KukaRobot::watch_rsi() {
  rsi_watch_timer_.expires_after(std::chrono::milliseconds(10));
  rsi_watch_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || state_ != LifecycleState::Active) return;
    if (!rsi_.robot_sending()) {
      state_ = LifecycleState::Error;
      fault(error(FaultStatus::Disconnected, "RSI: no packet from the robot for " + std::to_string(link_.rsi_silence_ms) +
                                                  " ms (RSI stopped on the KRC?)"));
      return;
    }
    watch_rsi();
  });
}

// ---- pose ----

std::optional<PoseSample> KukaRobot::latest_pose() const {
  const auto sample = rsi_.latest();
  if (!sample) return std::nullopt;
  const rsi::Cartesian& c = sample->actual;
  return PoseSample{from_kuka({c.x, c.y, c.z, c.a, c.b, c.c}), sample->received_at, sample->ipoc};
}

StandstillReport KukaRobot::standstill_report() const {
  const RsiStandstill s = rsi_.standstill();
  StandstillReport r;
  r.samples = s.samples;
  r.max_translation_mm = s.max_translation_mm;
  r.max_rotation_deg = s.max_rotation_deg;
  r.still = s.samples > 0 && s.max_translation_mm <= link_.standstill_tolerance_mm &&
            s.max_rotation_deg <= link_.standstill_tolerance_deg;
  return r;
}

KukaRobotStatistics KukaRobot::statistics() const {
  KukaRobotStatistics s = stats_;
  s.rsi = rsi_.statistics();
  return s;
}

}  // namespace thermocell::drivers::kuka
