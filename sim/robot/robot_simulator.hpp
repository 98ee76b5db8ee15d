#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "config/cell.hpp"
#include "core/clock.hpp"
#include "sim/link_fault.hpp"
#include "config/scene.hpp"
#include "protocols/kuka_eki.hpp"
#include "reconstruction/geometry/rigid.hpp"

// A KR C4 running the KRL program of drivers/kuka/krc, on loopback: an EKI peer
// (server when thermocell is the EKI client, client otherwise) that executes moves
// with a trapezoidal velocity profile in simulated time, and an RSI client that
// sends <Rob> every 4 or 12 ms of real time, counts late answers in Delay and stops
// RSI after the configured number of late answers in a row, like the controller.
//
// It keeps two poses: the reported one ($POS_ACT, what the controller believes)
// and the true one, the reported pose displaced by a pose-dependent absolute error
// with a slow thermal drift (the magnitudes of the seed thesis). The thermal scene
// simulator renders from the true pose.
namespace thermocell::sim {

// Trapezoidal move between two poses: translation and rotation share one time
// scale, so both start and end together; each respects its own speed limit.
class TrapezoidMove {
 public:
  TrapezoidMove(const Rigid3d& from, const Rigid3d& to, double speed_fraction, const config::RobotSimulation& limits);
  double duration_s() const { return duration_s_; }
  Rigid3d at(double t_s) const;  // clamped to [0, duration]

 private:
  double progress(double t_s) const;  // 0..1
  Rigid3d from_, to_;
  double duration_s_ = 0;
  double accel_s_ = 0;  // time spent accelerating (and braking)
};

// The absolute error of the simulated robot: base_true_tool = error * base_reported_tool.
// Smooth in the pose (the error changes little between neighbouring fields), its
// magnitude between the model's min and max, plus a drift that grows with time.
class RobotErrorField {
 public:
  RobotErrorField(config::RobotErrorModel model, std::uint64_t seed);
  Rigid3d error_at(const Rigid3d& reported, double hours_since_start) const;

 private:
  config::RobotErrorModel model_;
  std::array<Eigen::Vector3d, 4> wave_{};  // spatial frequencies (1/mm)
  std::array<double, 4> phase_{};
  Eigen::Vector3d drift_direction_ = Eigen::Vector3d::UnitZ();
};

struct RobotSimulatorOptions {
  config::RobotLinkConfig link;       // the daemon's view: EKI role and endpoints, RSI cycle and type
  config::RobotSimulation robot;      // limits, RSI timeout, faults
  config::RobotErrorModel error;
  std::uint64_t seed = 1;
  Rigid3d home;                       // base_from_tool at start
};

struct RobotSimulatorStatus {
  std::uint64_t moves_received = 0;
  std::uint64_t moves_completed = 0;
  std::uint64_t rsi_packets_sent = 0;
  std::uint64_t rsi_answers = 0;
  std::int64_t rsi_delay = 0;          // late or missing answers, as sent in Delay D
  bool rsi_running = false;
  bool rsi_timed_out = false;          // stopped after rsi_timeout_packets late answers in a row
  bool rsi_stopped_by_sensor = false;  // a <Sen> carried Stop = 1
  bool eki_connected = false;
  bool estop = false;
  bool moving = false;
  std::uint64_t eki_connections = 0;
  std::uint64_t eki_errors = 0;        // commands it could not read
  double last_correction_norm_mm = 0;  // of the RKorr last applied
};

class RobotSimulator {
 public:
  RobotSimulator(RobotSimulatorOptions options, const Clock& clock);
  ~RobotSimulator();
  RobotSimulator(const RobotSimulator&) = delete;
  RobotSimulator& operator=(const RobotSimulator&) = delete;

  // Starts the EKI peer and the RSI client (which sends to options.link.rsi).
  // In the client role (thermocell connects), eki port 0 lets the system pick one:
  // eki_port() tells which. Throws Error naming the endpoint when it cannot bind.
  void start();
  void stop();
  std::uint16_t eki_port() const { return eki_port_.load(); }

  Rigid3d reported_pose() const;  // $POS_ACT now
  Rigid3d true_pose() const;      // where the tool really is now
  Rigid3d true_pose_at(Clock::time_point t) const;
  RobotSimulatorStatus status() const;

  // Test and operator controls.
  void set_estop(bool on);
  // On the EKI link only; RSI goes on. Garbage: every EKI message sent is malformed XML.
  void set_link_fault(LinkFault fault);
  // Closes the EKI connection, as a KRC whose EKI channel restarts would; in the
  // server role it connects again by itself.
  void drop_eki();
  void restart_rsi();  // like restarting the KRL program after an RSI stop

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<std::uint16_t> eki_port_{0};
};

}  // namespace thermocell::sim
