#include "drivers/kuka/kuka_robot.hpp"

#include <boost/asio/ip/address.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/endpoint.hpp"
#include "core/logging.hpp"
#include "reconstruction/geometry/frames.hpp"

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

TcpLinkSettings link_settings(const config::RobotLinkConfig& c) {
  TcpLinkSettings s = TcpLinkSettings::to("robot", FaultSource::Robot, c.eki, std::chrono::milliseconds(c.eki_connect_timeout_ms));
  s.server = c.eki_role == config::RobotLinkConfig::EkiRole::Server;
  if (s.server) s.allowed_peer = config::robot_address(c);
  return s;
}

}  // namespace

KukaRobot::KukaRobot(asio::io_context& io, config::RobotLinkConfig link, config::RealtimeConfig realtime, const Clock& clock)
    : io_(io),
      link_config_((link.check(), link)),
      clock_(clock),
      rsi_(link, realtime, clock),
      link_(io, link_settings(link)),
      heartbeat_timer_(io),
      rsi_watch_timer_(io),
      // The driver refuses moves beyond eki.max_in_flight itself, and a stop is never
      // held back: nothing waits in this queue. Each waits for its own deadline on the
      // injected clock, like the motion it bounds.
      pending_(io, clock, link_, {std::numeric_limits<std::size_t>::max(), std::chrono::milliseconds(0)},
               {.send = [this](std::uint32_t sequence, Pending& p) { return send_pending(sequence, p); },
                .expired = [this](std::uint32_t, Pending p, const Fault&) { expired(std::move(p)); }}) {
  link_.set_handlers({[this] { on_connected(); }, [this](std::string_view bytes) { on_data(bytes); },
                      [this](const std::string& why) { link_lost(why); }});
}

KukaRobot::~KukaRobot() {
  link_.close();
  rsi_.stop();
}

void KukaRobot::fault(const Fault& e) {
  const bool active = state() == LifecycleState::Active;
  if (active) logging::get("robot")->error("{}; the sequencer will abort and keep the robot stopped", e.to_string());
  raise_fault(e, Notify::IfActive);
}

// ---- lifecycle ----

void KukaRobot::on_configure(Deadline deadline, Completion<> done) {
  try {
    rsi_.start();
  } catch (const FaultException& e) {
    done(e.fault());
    return;
  }
  auto timer = std::make_shared<AsioTimer>(io_);
  auto once = std::make_shared<Completion<>>(std::move(done));
  on_first_state_ = [timer, once] {
    timer->cancel();
    if (*once) std::exchange(*once, nullptr)(Done{});
  };
  timer->expires_at(deadline);
  timer->async_wait([this, once](const boost::system::error_code& ec) {
    if (ec || !*once) return;
    on_first_state_ = nullptr;
    std::exchange(*once, nullptr)(error(FaultStatus::Timeout, "no EKI state message from the robot at " + link_config_.eki.to_string() +
                                                                   " before the deadline; is the KRL program running?"));
  });
  if (link_.up()) {
    send(eki::encode(eki::StateQuery{pending_.new_id()}));  // the answer completes configure
    return;
  }
  // Not connected: open the link, unless a reconnection is already under way.
  if (!link_.wanted()) open_link();
}

void KukaRobot::on_activate(Deadline deadline, Completion<> done) {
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
      done(Done{});
      watch_rsi();
      *poll = nullptr;
      return;
    }
    if (clock_.now() >= deadline) {
      done(error(FaultStatus::Timeout, "no RSI packet from the robot on " + link_config_.rsi.to_string() +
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

void KukaRobot::on_deactivate(Deadline, Completion<> done) {
  rsi_watch_timer_.cancel();
  done(Done{});
}

void KukaRobot::on_make_safe(Deadline deadline, Completion<> done) {
  rsi_.set_correction({});
  rsi_watch_timer_.cancel();
  if (!link_.up()) {
    fail_pending(FaultStatus::Cancelled, "made safe", false);
    done(error(FaultStatus::Disconnected, "no EKI link: cannot command a stop; the KRL program brakes on link loss"));
    return;
  }
  stop(deadline, std::move(done));
}

// ---- commands ----

std::size_t KukaRobot::moves_in_flight() const {
  return pending_.count_in_flight([](const Pending& p) { return p.is_move(); });
}

Clock::time_point KukaRobot::move_deadline(const MoveCommand& command) const {
  // Distance from where the robot is (RSI), or was (last in position); unknown: 2 m.
  double distance = 2000, angle_deg = 180;
  if (const auto pose = latest_pose()) {
    distance = (command.base_from_tool_target.translation() - pose->base_from_tool.translation()).norm();
    angle_deg = rotation_angle_between(command.base_from_tool_target, pose->base_from_tool) * 180 / std::numbers::pi;
  }
  const double fraction = std::clamp(command.speed_pct, 0.1, 100.0) / 100;
  const double travel = std::max(distance / (link_config_.speed_at_100pct_mm_s * fraction),
                                 angle_deg / (link_config_.rotation_at_100pct_deg_s * fraction));
  return clock_.now() + seconds(travel + link_config_.move_deadline_margin_s);
}

void KukaRobot::move(const MoveCommand& command, Deadline deadline, Completion<MoveDone> done) {
  if (state() != LifecycleState::Active) {
    done(error(FaultStatus::InvalidState, std::string("move in state ") + std::string(to_string(state()))));
    return;
  }
  if (!link_.up()) {
    done(error(FaultStatus::Disconnected, "no EKI link to " + link_config_.eki.to_string()));
    return;
  }
  if (moves_in_flight() >= static_cast<std::size_t>(link_config_.eki_max_in_flight)) {
    done(error(FaultStatus::InvalidState,
               "a move is already in flight (limit " + std::to_string(link_config_.eki_max_in_flight) + ", eki.max_in_flight)"));
    return;
  }
  eki::MoveCommand m;
  m.motion = command.motion == config::RobotMotion::Kind::Lin ? eki::MoveCommand::Motion::Lin : eki::MoveCommand::Motion::Ptp;
  m.base = command.base_number;
  m.tool = command.tool_number;
  m.speed_pct = command.speed_pct;
  m.target = to_frame(command.base_from_tool_target);

  Pending p;
  p.log_line = fmt::format("field {}: {} to X {:.2f} Y {:.2f} Z {:.2f} A {:.3f} B {:.3f} C {:.3f} ({} %)", command.field_id,
                           m.motion == eki::MoveCommand::Motion::Lin ? "LIN" : "PTP", m.target.x, m.target.y, m.target.z,
                           m.target.a, m.target.b, m.target.c, m.speed_pct);
  p.command = m;
  p.move_done = std::move(done);
  ++stats_.moves_sent;
  pending_.push(std::move(p), std::min(deadline, move_deadline(command)));
}

Result<> KukaRobot::send_pending(std::uint32_t sequence, Pending& p) {
  p.sequence = sequence;
  p.sent_real = std::chrono::steady_clock::now();
  if (p.is_move()) logging::get("robot")->info("{}, seq {}", p.log_line, sequence);
  std::string message = std::visit(
      [sequence](auto command) {
        command.sequence = sequence;
        return eki::encode(command);
      },
      p.command);
  return link_.send(std::move(message));
}

void KukaRobot::stop(Deadline deadline, Completion<> done) {
  // Moves still pending are cancelled now: whatever the robot answers, nothing waits on them.
  fail_pending(FaultStatus::Cancelled, "stopped by thermocell", true);
  if (!link_.up()) {
    done(error(FaultStatus::Disconnected, "no EKI link: cannot command a stop; the KRL program brakes on link loss"));
    return;
  }
  Pending p;
  p.command = eki::StopCommand{};
  p.stop_done = std::move(done);
  pending_.push(std::move(p), deadline);
}

void KukaRobot::expired(Pending p) {
  const bool was_move = p.is_move();
  p.end(error(FaultStatus::Timeout, was_move ? p.what() + " not in position before its deadline; stopping the robot"
                                             : p.what() + " not confirmed before its deadline"));
  // Never leave the robot moving on a command we gave up on.
  if (was_move && link_.up()) {
    stop(clock_.now() + std::chrono::seconds(5), [](Result<> r) {
      if (!r) logging::get("robot")->error("stop after a move timeout: {}", r.error().to_string());
    });
  }
}

void KukaRobot::complete(std::uint32_t sequence, const Fault* e, const eki::InPosition* in_position) {
  const bool known = pending_.answer(sequence, [&](Pending& p) {
    if (e != nullptr) return p.end(*e);
    if (!p.is_move()) return p.stop_done(Done{});
    MoveDone d;
    d.base_from_tool_actual = from_frame(in_position->actual);
    d.axes_deg = in_position->axes;
    d.in_position_at = clock_.now();
    ++stats_.moves_done;
    p.move_done(d);
  });
  if (!known) ++stats_.stale_answers;
}

void KukaRobot::fail_pending(FaultStatus status, const std::string& why, bool moves_only) {
  pending_.fail_all(error(status, why), [moves_only](const Pending& p) { return !moves_only || p.is_move(); });
}

// ---- answers ----

void KukaRobot::on_message(const eki::RobotMessage& message) {
  if (const auto* a = std::get_if<eki::Accepted>(&message)) {
    Pending* pending = pending_.in_flight(a->sequence);
    if (pending == nullptr) {
      ++stats_.stale_answers;
      return;
    }
    stats_.last_move_round_trip_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - pending->sent_real).count();
    if (pending->is_move()) {
      pending->accepted = true;
    } else {
      complete(a->sequence, nullptr, nullptr);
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
    if (state() == LifecycleState::Active) {
      if (s->emergency_stop && !was_stopped) {
        fault(error(FaultStatus::SafetyStop, "the robot reports an emergency stop"));
      } else if (!s->program_running && was_running) {
        fault(error(FaultStatus::DeviceFault, "the KRL program stopped (drives " +
                                                   std::string(s->drives_on ? "on" : "off") + ")"));
      }
    }
  }
}

// ---- EKI link ----

void KukaRobot::open_link() {
  link_.open([this](Result<> r) {
    if (!r.ok()) {
      if (r.error().status == FaultStatus::ConfigurationError) {
        raise_fault(error(FaultStatus::ConfigurationError, "EKI: " + r.error().detail));
      } else {
        logging::get("robot")->debug("EKI: {}; the link keeps trying", r.error().detail);
      }
      return;
    }
    if (link_.up()) on_connected();  // the client role's first connection
  });
}

void KukaRobot::on_connected() {
  framer_ = eki::Framer("Robot");
  ++stats_.eki_connections;
  unanswered_heartbeats_ = 0;
  logging::get("robot")->info("EKI link to {} up", link_.peer());
  heartbeat();
}

void KukaRobot::on_data(std::string_view bytes) {
  const std::uint64_t generation = link_.generation();
  const auto out = framer_.feed(bytes);
  if (!out.error.empty()) {
    ++stats_.protocol_errors;
    logging::get("robot")->warn("EKI from {}: {}", link_.peer(), out.error);
  }
  for (const auto& text : out.messages) {
    const auto decoded = eki::decode_robot(text);
    if (!decoded.message) {
      ++stats_.protocol_errors;
      logging::get("robot")->warn("EKI from {}: {} in '{}'", link_.peer(), decoded.error, text.substr(0, 120));
      continue;
    }
    // Only a message we can read shows the KRC alive: one that answers nothing
    // but garbage is as dead as a silent one, and the heartbeat says so.
    unanswered_heartbeats_ = 0;
    on_message(*decoded.message);
    if (generation != link_.generation()) return;  // the message ended this connection
  }
}

void KukaRobot::send(std::string message) {
  if (!link_.up()) return;
  const Result<> sent = link_.send(std::move(message));
  if (!sent.ok()) logging::get("robot")->warn("EKI: {}", sent.error().detail);
}

void KukaRobot::link_lost(const std::string& why) {
  ++stats_.eki_link_drops;
  heartbeat_timer_.cancel();
  robot_state_.reset();
  const std::string detail = "EKI link to " + link_.peer() + " lost (" + why + ")";
  fault(error(FaultStatus::Disconnected, detail));
  // Not resent after a reconnect: the robot may have executed it; the sequencer decides.
  fail_pending(FaultStatus::Disconnected, detail + "; not resent", false);
}

void KukaRobot::heartbeat() {
  // A state query every heartbeat; three of them in a row without a readable
  // message: the link is dead even if TCP has not noticed (a pulled cable, a KRC that
  // froze or talks garbage). Counted in heartbeats, not read off the clock: a loop
  // held up for a while (a model being built) has not heard the robot either, and
  // the answers waiting in the socket are read before the next heartbeat.
  const std::uint64_t generation = link_.generation();
  const auto period = std::chrono::milliseconds(link_config_.eki_heartbeat_ms);
  if (unanswered_heartbeats_ >= 3) {
    ++stats_.heartbeat_timeouts;
    link_.drop("no readable message for 3 heartbeats of " + std::to_string(link_config_.eki_heartbeat_ms) + " ms");
    return;
  }
  ++unanswered_heartbeats_;
  send(eki::encode(eki::StateQuery{pending_.new_id()}));
  heartbeat_timer_.expires_after(period);
  heartbeat_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (!ec && generation == link_.generation() && link_.up()) heartbeat();
  });
}

void KukaRobot::watch_rsi() {
  rsi_watch_timer_.expires_after(std::chrono::milliseconds(10));
  rsi_watch_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || state() != LifecycleState::Active) return;
    log_foreign_rsi();
    if (!rsi_.robot_sending()) {
      fault(error(FaultStatus::Disconnected, "RSI: no packet from the robot for " + std::to_string(link_config_.rsi_silence_ms) +
                                                  " ms (RSI stopped on the KRC?)"));
      return;
    }
    watch_rsi();
  });
}

void KukaRobot::log_foreign_rsi() {
  const RsiStatistics s = rsi_.statistics();
  if (s.foreign_packets == foreign_rsi_logged_) return;
  std::uint64_t held = 0;
  if (!foreign_rsi_log_.allow(held)) return;
  const std::uint32_t a = s.last_foreign_sender;
  logging::get("robot")->warn("RSI: {} datagrams from senders other than the robot ({}) ignored, the last from {}.{}.{}.{}",
                              s.foreign_packets - foreign_rsi_logged_, config::robot_address(link_config_), a >> 24,
                              (a >> 16) & 0xFF, (a >> 8) & 0xFF, a & 0xFF);
  foreign_rsi_logged_ = s.foreign_packets;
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
  r.still = s.samples > 0 && s.max_translation_mm <= link_config_.standstill_tolerance_mm &&
            s.max_rotation_deg <= link_config_.standstill_tolerance_deg;
  return r;
}

KukaRobotStatistics KukaRobot::statistics() const {
  KukaRobotStatistics s = stats_;
  s.rsi = rsi_.statistics();
  s.eki_refused_peers = link_.statistics().refused_peers;
  return s;
}

}  // namespace thermocell::drivers::kuka
