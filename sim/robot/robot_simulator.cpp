#include "sim/robot/robot_simulator.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <random>
#include <string>

#include "core/acceptor.hpp"
#include "core/endpoint.hpp"
#include "core/error.hpp"
#include "core/logging.hpp"
#include "protocols/kuka_rsi.hpp"
#include "reconstruction/geometry/frames.hpp"

namespace thermocell::sim {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;

namespace {

constexpr double kDeg = std::numbers::pi / 180;

rsi::Cartesian to_cartesian(const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  return {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg};
}

eki::Frame to_frame(const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  return {k.x_mm, k.y_mm, k.z_mm, k.a_deg, k.b_deg, k.c_deg};
}

// Not a kinematic model: axis values that change smoothly with the pose, enough to
// be recorded and compared, not to be used.
rsi::Axes pseudo_axes(const Rigid3d& pose) {
  const KukaPose k = to_kuka(pose);
  const double radius = std::hypot(k.x_mm, k.y_mm);
  return {std::atan2(k.y_mm, k.x_mm) / kDeg, -90 + k.z_mm / 20, 90 - radius / 30, k.c_deg, k.b_deg, k.a_deg};
}

double seconds_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

TrapezoidMove::TrapezoidMove(const Rigid3d& from, const Rigid3d& to, double speed_fraction,
                             const config::RobotSimulation& limits)
    : from_(from), to_(to) {
  const double f = std::clamp(speed_fraction, 0.001, 1.0);
  const double distance = (to.translation() - from.translation()).norm();
  const double angle_deg = rotation_angle_between(from, to) / kDeg;
  const double v = limits.max_speed_mm_s * f;
  const double a = limits.max_accel_mm_s2;
  // Translation: a trapezoid (or a triangle when the move is too short to reach v).
  double t_translation = 0;
  if (distance > 0) {
    t_translation = distance >= v * v / a ? distance / v + v / a : 2 * std::sqrt(distance / a);
  }
  const double t_rotation = angle_deg / (limits.max_rotation_deg_s * f);
  duration_s_ = std::max(t_translation, t_rotation);
  // One profile for both: accelerate over a quarter of the move at most.
  accel_s_ = std::min(duration_s_ / 4, v / a);
}

double TrapezoidMove::progress(double t) const {
  if (duration_s_ <= 0) return 1;
  t = std::clamp(t, 0.0, duration_s_);
  const double T = duration_s_, ta = accel_s_;
  const double v_peak = 1 / (T - ta);  // area under the trapezoid is 1
  if (ta <= 0) return t / T;
  if (t < ta) return 0.5 * v_peak / ta * t * t;
  if (t <= T - ta) return 0.5 * v_peak * ta + v_peak * (t - ta);
  const double r = T - t;
  return 1 - 0.5 * v_peak / ta * r * r;
}

Rigid3d TrapezoidMove::at(double t) const {
  const double s = progress(t);
  const Eigen::Vector3d p = from_.translation() + s * (to_.translation() - from_.translation());
  return Rigid3d(from_.rotation().slerp(s, to_.rotation()), p);
}

RobotErrorField::RobotErrorField(config::RobotErrorModel model, std::uint64_t seed) : model_(model) {
  std::mt19937_64 random(seed ^ 0x726f626f74ULL);
  std::uniform_real_distribution<double> unit(-1, 1), phase(0, 2 * std::numbers::pi);
  // Wavelengths of 1.5-3 m: the error varies over the working range, not between
  // neighbouring millimetres (thesis: 0.5-2.6 mm depending on the pose).
  for (std::size_t i = 0; i < wave_.size(); ++i) {
    Eigen::Vector3d d(unit(random), unit(random), unit(random));
    d.normalize();
    const double wavelength_mm = 1500 + 1500 * (0.5 + 0.5 * unit(random));
    wave_[i] = d * (2 * std::numbers::pi / wavelength_mm);
    phase_[i] = phase(random);
  }
  drift_direction_ = Eigen::Vector3d(0.2 * unit(random), 0.2 * unit(random), 1).normalized();
}

Rigid3d RobotErrorField::error_at(const Rigid3d& reported, double hours) const {
  const Eigen::Vector3d& p = reported.translation();
  const auto wave = [&](std::size_t i) { return std::sin(wave_[i].dot(p) + phase_[i]); };
  const double magnitude =
      model_.position_error_min_mm + (model_.position_error_max_mm - model_.position_error_min_mm) * 0.5 * (1 + wave(0));
  Eigen::Vector3d direction(wave(1), wave(2), wave(3) + 0.5);
  if (direction.norm() < 1e-6) direction = Eigen::Vector3d::UnitZ();
  direction.normalize();
  // Thermal drift: the warm-up until the motors settle, then the steady rate.
  const double warm_up = model_.warm_up_drift_mm * (1 - std::exp(-std::max(0.0, hours) * 60 / model_.warm_up_minutes));
  const Eigen::Vector3d offset =
      magnitude * direction + (warm_up + model_.thermal_drift_mm_per_h * std::max(0.0, hours)) * drift_direction_;
  const Eigen::Vector3d axis = Eigen::Vector3d(wave(2), wave(3), wave(1)).normalized();
  const double angle = model_.orientation_error_deg * kDeg * wave(0);
  const Eigen::Quaterniond q(Eigen::AngleAxisd(angle, axis.allFinite() ? axis : Eigen::Vector3d::UnitX()));
  // Rotation about the tool point, then the offset: true = error * reported.
  const Eigen::Vector3d t = p + offset - q * p;
  return Rigid3d(q, t);
}

struct RobotSimulator::Impl {
  Impl(RobotSimulatorOptions o, const Clock& c)
      : options(std::move(o)),
        clock(c),
        errors(options.error, options.seed),
        work(asio::make_work_guard(io)),
        acceptor(io, {"sim.robot", "robot simulator's EKI listener", {}, 0}),
        socket(io),
        move_timer(io),
        fault_timer(io),
        connect_timer(io) {
    rest = options.home;
    started_at = clock.now();
  }

  RobotSimulatorOptions options;
  const Clock& clock;
  RobotErrorField errors;
  Clock::time_point started_at;

  // Motion, shared by the EKI thread (commands) and the RSI thread (poses).
  mutable std::mutex mutex;
  Rigid3d rest;                              // where the robot stands when not moving
  std::optional<TrapezoidMove> motion;       // the move in progress
  Clock::time_point motion_started;
  Clock::time_point creep_since;
  Eigen::Vector3d correction = Eigen::Vector3d::Zero();  // RKorr accumulated (RSI #RELATIVE)
  RobotSimulatorStatus status;

  Rigid3d reported_locked(Clock::time_point t) const {
    Rigid3d pose = rest;
    if (motion) pose = motion->at(seconds_between(motion_started, t));
    Eigen::Vector3d p = pose.translation() + correction;
    if (!motion && options.robot.faults.creep_mm_s > 0) {
      p.x() += options.robot.faults.creep_mm_s * std::max(0.0, seconds_between(creep_since, t));
    }
    return Rigid3d(pose.rotation(), p);
  }
  Rigid3d true_locked(Clock::time_point t) const {
    const Rigid3d reported = reported_locked(t);
    return errors.error_at(reported, seconds_between(started_at, t) / 3600) * reported;
  }

  // ---- EKI (its own Asio thread) ----
  asio::io_context io;
  asio::executor_work_guard<asio::io_context::executor_type> work;
  std::thread eki_thread;
  Acceptor<tcp> acceptor;
  tcp::socket socket;
  asio::steady_timer move_timer;
  asio::steady_timer fault_timer;
  asio::steady_timer connect_timer;
  eki::Framer framer{"Thermocell"};
  std::array<char, 4096> read_buffer{};
  std::deque<std::string> write_queue;
  std::uint64_t connection_generation = 0;  // bumped when a connection ends
  struct Move {
    eki::MoveCommand command;
    int number = 0;  // in the order received, from 1 (what the fault options count)
  };
  std::deque<Move> pending;     // accepted, not started
  std::optional<Move> current;  // executing
  std::uint64_t moves_counted = 0;

  // ---- RSI (its own thread) ----
  std::thread rsi_thread;
  std::atomic<bool> running{false};
  std::atomic<bool> rsi_restart{false};

  std::atomic<LinkFault> link_fault{LinkFault::None};

  void send(std::string message) {
    if (!socket.is_open()) return;  // EKI_Send fails without a connection; the message is lost
    if (link_fault == LinkFault::Silent) return;
    if (link_fault == LinkFault::Garbage) message = "<Robot><State mode=\"EXT\"></Robot>\n";
    write_queue.push_back(std::move(message));
    if (write_queue.size() == 1) write_next();
  }
  void write_next() {
    const std::uint64_t generation = connection_generation;
    asio::async_write(socket, asio::buffer(write_queue.front()), [this, generation](boost::system::error_code ec, std::size_t) {
      // A write of a connection that has since been replaced: its queue is gone.
      if (generation != connection_generation) return;
      if (ec) {
        write_queue.clear();
        return;
      }
      write_queue.pop_front();
      if (!write_queue.empty()) write_next();
    });
  }

  void accept() {
    // One client at a time, like an EKI channel: a new connection replaces the old.
    acceptor.start({.peer =
                        [this](tcp::socket peer) {
                          drop_connection();
                          socket = std::move(peer);
                          connected();
                        },
                    .sessions = nullptr,
                    .busy = nullptr});
  }
  void connect() {
    const tcp::endpoint ours(asio::ip::make_address(options.link.eki.host), options.link.eki.port);
    socket.async_connect(ours, [this](boost::system::error_code ec) {
      if (!ec) {
        connected();
        return;
      }
      boost::system::error_code ignored;
      socket.close(ignored);
      connect_timer.expires_after(std::chrono::milliseconds(100));
      connect_timer.async_wait([this](boost::system::error_code e) {
        if (!e && running) connect();
      });
    });
  }
  void connected() {
    boost::system::error_code ignored;
    socket.set_option(tcp::no_delay(true), ignored);  // small XML messages: no Nagle delay
    framer = eki::Framer("Thermocell");
    {
      std::lock_guard lock(mutex);
      status.eki_connected = true;
      ++status.eki_connections;
    }
    read();
  }
  void drop_connection() {
    ++connection_generation;
    boost::system::error_code ignored;
    socket.shutdown(tcp::socket::shutdown_both, ignored);
    socket.close(ignored);
    write_queue.clear();
    std::lock_guard lock(mutex);
    status.eki_connected = false;
  }
  void lost_connection() {
    drop_connection();
    if (options.link.eki_role == config::RobotLinkConfig::EkiRole::Server && running) {
      connect_timer.expires_after(std::chrono::milliseconds(100));
      connect_timer.async_wait([this](boost::system::error_code e) {
        if (!e && running) connect();
      });
    }
  }
  void read() {
    const std::uint64_t generation = connection_generation;
    socket.async_read_some(asio::buffer(read_buffer), [this, generation](boost::system::error_code ec, std::size_t n) {
      if (generation != connection_generation) return;
      if (ec) {
        if (ec != asio::error::operation_aborted) lost_connection();
        return;
      }
      const auto out = framer.feed(std::string_view(read_buffer.data(), n));
      if (!out.error.empty()) {
        std::lock_guard lock(mutex);
        ++status.eki_errors;
      }
      for (const auto& message : out.messages) handle(message);
      if (socket.is_open()) read();
    });
  }

  eki::RobotState robot_state() const {
    eki::RobotState s;
    s.mode = eki::RobotState::Mode::Ext;
    std::lock_guard lock(mutex);
    s.drives_on = !status.estop;
    s.program_running = !status.estop && !status.rsi_timed_out;
    s.emergency_stop = status.estop;
    return s;
  }

  void handle(const std::string& message) {
    const auto decoded = eki::decode_command(message);
    if (!decoded.message) {
      std::lock_guard lock(mutex);
      ++status.eki_errors;
      return;
    }
    if (const auto* q = std::get_if<eki::StateQuery>(&*decoded.message)) {
      (void)q;
      send(eki::encode(robot_state()));
    } else if (const auto* s = std::get_if<eki::StopCommand>(&*decoded.message)) {
      halt("cancelled by Stop", 2);
      send(eki::encode(eki::Accepted{s->sequence}));
    } else if (const auto* m = std::get_if<eki::MoveCommand>(&*decoded.message)) {
      receive_move(*m);
    }
  }

  void receive_move(const eki::MoveCommand& m) {
    const int number = static_cast<int>(++moves_counted);
    const config::RobotFaults& faults = options.robot.faults;
    {
      std::lock_guard lock(mutex);
      ++status.moves_received;
    }
    const eki::RobotState state = robot_state();
    if (state.emergency_stop) {
      send(eki::encode(eki::RobotError{m.sequence, 1, "Emergency stop is active"}));
      return;
    }
    if (!state.program_running) {
      send(eki::encode(eki::RobotError{m.sequence, 3, "Program stopped: RSI timeout"}));
      return;
    }
    if (faults.refuse_move == number) {
      send(eki::encode(eki::RobotError{m.sequence, 1402, "Software limit switch A3"}));
      return;
    }
    send(eki::encode(eki::Accepted{m.sequence}));
    pending.push_back({m, number});
    if (!current) start_next();
  }

  void start_next() {
    if (pending.empty()) return;
    current = pending.front();
    pending.pop_front();
    const eki::Frame& t = current->command.target;
    const Rigid3d target = from_kuka({t.x, t.y, t.z, t.a, t.b, t.c});
    const auto now = clock.now();
    double duration = 0;
    {
      std::lock_guard lock(mutex);
      const Rigid3d from = reported_locked(now);
      correction.setZero();
      motion.emplace(from, target, current->command.speed_pct / 100, options.robot);
      motion_started = now;
      status.moving = true;
      duration = motion->duration_s();
    }
    const int number = current->number;
    const config::RobotFaults& faults = options.robot.faults;
    const auto sim = [](double s) { return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)); };
    move_timer.expires_after(clock.real_wait(sim(duration)));
    move_timer.async_wait([this](boost::system::error_code ec) {
      if (!ec) arrive();
    });
    if (faults.disconnect_in_move == number || faults.estop_in_move == number) {
      const bool estop = faults.estop_in_move == number;
      fault_timer.expires_after(clock.real_wait(sim(duration / 2)));
      fault_timer.async_wait([this, estop](boost::system::error_code ec) {
        if (ec) return;
        if (estop) {
          set_estop(true);
        } else {
          lost_connection();
        }
      });
    }
  }

  void arrive() {
    if (!current) return;
    const auto now = clock.now();
    eki::InPosition done;
    done.sequence = current->command.sequence;
    {
      std::lock_guard lock(mutex);
      rest = reported_locked(now);
      motion.reset();
      creep_since = now;
      status.moving = false;
      ++status.moves_completed;
      done.actual = to_frame(rest);
      const rsi::Axes axes = pseudo_axes(rest);
      std::copy(axes.begin(), axes.end(), done.axes.begin());
    }
    current.reset();
    send(eki::encode(done));
    start_next();
  }

  // Stops where the robot is; every move not finished gets an error with `code`.
  void halt(const std::string& why, int code) {
    move_timer.cancel();
    fault_timer.cancel();
    const auto now = clock.now();
    {
      std::lock_guard lock(mutex);
      rest = reported_locked(now);
      motion.reset();
      creep_since = now;
      status.moving = false;
    }
    if (current) send(eki::encode(eki::RobotError{current->command.sequence, code, why}));
    for (const auto& m : pending) send(eki::encode(eki::RobotError{m.command.sequence, code, why}));
    current.reset();
    pending.clear();
  }

  void set_estop(bool on) {
    {
      std::lock_guard lock(mutex);
      status.estop = on;
    }
    if (on) {
      halt("Emergency stop", 1);
      send(eki::encode(robot_state()));
    }
  }

  void rsi_timed_out() {
    {
      std::lock_guard lock(mutex);
      status.rsi_timed_out = true;
    }
    halt("RSI: communication timeout, program stopped", 3);
    send(eki::encode(robot_state()));
  }

  // ---- RSI client ----
  void rsi_loop() {
    const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(options.link.rsi.port);
    inet_pton(AF_INET, options.link.rsi.host.c_str(), &to.sin_addr);
    const std::int64_t cycle_ns = static_cast<std::int64_t>(options.link.rsi_cycle_ms) * 1'000'000;
    const double window_ms =
        options.robot.rsi_reply_window_ms > 0 ? options.robot.rsi_reply_window_ms : options.link.rsi_cycle_ms;
    const auto window_ns = static_cast<std::int64_t>(window_ms * 1e6);
    const config::RobotFaults& faults = options.robot.faults;
    char out[2048];
    char in[rsi::kMaxPacketBytes + 1];
    std::uint64_t cycle = 0;
    std::uint64_t ipoc = 1'000'000;
    int late_in_row = 0;
    bool stopped = false;
    timespec next{};
    clock_gettime(CLOCK_MONOTONIC, &next);
    {
      std::lock_guard lock(mutex);
      status.rsi_running = true;
    }
    while (running) {
      if (rsi_restart.exchange(false)) {
        stopped = false;
        late_in_row = 0;
        std::lock_guard lock(mutex);
        status.rsi_timed_out = status.rsi_stopped_by_sensor = false;
        status.rsi_running = true;
      }
      next.tv_nsec += cycle_ns;
      while (next.tv_nsec >= 1'000'000'000) {
        next.tv_nsec -= 1'000'000'000;
        ++next.tv_sec;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
      ++cycle;
      ipoc += static_cast<std::uint64_t>(options.link.rsi_cycle_ms);  // IPOC counts milliseconds
      if (stopped) continue;

      rsi::RobotPacket packet;
      std::snprintf(packet.type.data(), packet.type.size(), "%s", options.link.rsi_sensor_type.c_str());
      {
        std::lock_guard lock(mutex);
        const Rigid3d pose = reported_locked(clock.now());
        packet.actual = packet.commanded = to_cartesian(pose);
        packet.axes_actual = packet.axes_commanded = pseudo_axes(pose);
        packet.delay = status.rsi_delay;
      }
      packet.has_actual = packet.has_commanded = packet.has_axes_actual = packet.has_axes_commanded = true;
      packet.has_delay = true;
      packet.ipoc = ipoc;
      std::size_t n = rsi::write_robot(packet, out, sizeof(out));
      const auto every = [&](int k) { return k > 0 && cycle % static_cast<std::uint64_t>(k) == 0; };
      if (every(faults.rsi_drop_every)) n = 0;
      if (every(faults.rsi_garble_every)) n = std::min<std::size_t>(n, 40);
      if (every(faults.rsi_late_every)) {
        const timespec late{0, static_cast<long>(faults.rsi_late_ms * 1e6)};
        clock_nanosleep(CLOCK_MONOTONIC, 0, &late, nullptr);
      }
      const std::int64_t sent_ns = monotonic_ns();
      if (n > 0) {
        ::sendto(fd, out, n, 0, reinterpret_cast<const sockaddr*>(&to), sizeof(to));
        std::lock_guard lock(mutex);
        ++status.rsi_packets_sent;
      }
      // Wait for the answer until the window closes; a lost packet has none.
      bool answered = false;
      while (n > 0 && !answered) {
        const std::int64_t left_ns = sent_ns + window_ns - monotonic_ns();
        if (left_ns <= 0) break;
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, static_cast<int>(std::max<std::int64_t>(1, left_ns / 1'000'000))) <= 0) continue;
        const ssize_t got = ::recv(fd, in, sizeof(in), MSG_DONTWAIT);
        if (got <= 0) continue;
        if (monotonic_ns() - sent_ns > window_ns) break;  // arrived, but too late
        rsi::SensorPacket answer;
        if (rsi::parse_sensor(std::string_view(in, static_cast<std::size_t>(got)), answer) != rsi::ParseError::None ||
            answer.ipoc != ipoc) {
          continue;  // an answer to an older packet, or garbage: still waiting for ours
        }
        answered = true;
        std::lock_guard lock(mutex);
        ++status.rsi_answers;
        if (answer.has_cartesian) {
          const Eigen::Vector3d k(answer.cartesian.x, answer.cartesian.y, answer.cartesian.z);
          correction += k;
          status.last_correction_norm_mm = k.norm();
        }
        if (answer.stop) {
          status.rsi_stopped_by_sensor = true;
          status.rsi_running = false;
          stopped = true;
        }
      }
      // Drain answers that came too late so they cannot pass for the next cycle's.
      while (::recv(fd, in, sizeof(in), MSG_DONTWAIT) > 0) {
      }
      if (n > 0 && !answered) {
        bool timed_out = false;
        {
          std::lock_guard lock(mutex);
          ++status.rsi_delay;
          timed_out = ++late_in_row >= options.robot.rsi_timeout_packets;
          if (timed_out) status.rsi_running = false;
        }
        if (timed_out) {
          stopped = true;
          asio::post(io, [this] { rsi_timed_out(); });
        }
      } else if (answered) {
        late_in_row = 0;
      }
    }
    ::close(fd);
    std::lock_guard lock(mutex);
    status.rsi_running = false;
  }
};

RobotSimulator::RobotSimulator(RobotSimulatorOptions options, const Clock& clock)
    : impl_(std::make_unique<Impl>(std::move(options), clock)) {}

RobotSimulator::~RobotSimulator() { stop(); }

void RobotSimulator::start() {
  Impl& s = *impl_;
  if (s.running) return;
  if (s.options.link.eki_role == config::RobotLinkConfig::EkiRole::Client) {
    // thermocell is the client: the simulated KRC listens.
    const boost::system::error_code ec = listen_on(s.acceptor.listener(), s.options.link.eki);
    if (ec) throw Error("robot simulator: cannot listen for EKI on " + s.options.link.eki.to_string() + ": " + ec.message());
    eki_port_ = s.acceptor.listener().local_endpoint().port();
    s.accept();
  } else {
    eki_port_ = s.options.link.eki.port;
    s.connect();
  }
  s.running = true;
  s.eki_thread = std::thread([&s] { s.io.run(); });
  s.rsi_thread = std::thread([&s] { s.rsi_loop(); });
  logging::get("sim.robot")->info("robot simulator: EKI {} port {}, RSI to {} every {} ms",
                                  s.options.link.eki_role == config::RobotLinkConfig::EkiRole::Client ? "listening on" : "connecting to",
                                  eki_port_.load(), s.options.link.rsi.to_string(), s.options.link.rsi_cycle_ms);
}

void RobotSimulator::stop() {
  Impl& s = *impl_;
  if (!s.running.exchange(false)) return;
  if (s.rsi_thread.joinable()) s.rsi_thread.join();
  asio::post(s.io, [&s] {
    s.acceptor.close();
    s.drop_connection();
    s.move_timer.cancel();
    s.fault_timer.cancel();
    s.connect_timer.cancel();
  });
  s.work.reset();
  if (s.eki_thread.joinable()) s.eki_thread.join();
}

Rigid3d RobotSimulator::reported_pose() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->reported_locked(impl_->clock.now());
}

Rigid3d RobotSimulator::true_pose() const { return true_pose_at(impl_->clock.now()); }

Rigid3d RobotSimulator::true_pose_at(Clock::time_point t) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->true_locked(t);
}

RobotSimulatorStatus RobotSimulator::status() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->status;
}

void RobotSimulator::set_link_fault(LinkFault fault) { impl_->link_fault = fault; }

void RobotSimulator::drop_eki() {
  asio::post(impl_->io, [this] { impl_->lost_connection(); });
}

void RobotSimulator::set_estop(bool on) {
  asio::post(impl_->io, [this, on] { impl_->set_estop(on); });
}

void RobotSimulator::restart_rsi() { impl_->rsi_restart = true; }

}  // namespace thermocell::sim
