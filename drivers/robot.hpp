#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "config/plan.hpp"
#include "drivers/device.hpp"
#include "reconstruction/geometry/rigid.hpp"

namespace thermocell::drivers {

struct MoveCommand {
  int field_id = 0;
  // Target of the commanded tool in the commanded base, what the KRC moves to.
  Rigid3d base_from_tool_target;
  int base_number = 1;
  int tool_number = 0;
  config::RobotMotion::Kind motion = config::RobotMotion::Kind::Ptp;
  double speed_pct = 30;
};

struct MoveDone {
  Rigid3d base_from_tool_actual;      // $POS_ACT when in position
  std::array<double, 6> axes_deg{};   // $AXIS_ACT
  Clock::time_point in_position_at;
};

// One RSI cycle's actual pose, published lock-free by the RSI thread.
struct PoseSample {
  Rigid3d base_from_tool;
  Clock::time_point received_at;
  std::uint64_t ipoc = 0;
};

// How far the robot moved since mark_standstill_reference(), from every RSI sample.
struct StandstillReport {
  bool still = false;
  double max_translation_mm = 0;
  double max_rotation_deg = 0;
  std::uint64_t samples = 0;
};

class Robot : public Device {
 public:
  // Completes when the robot reports in position, with its actual pose.
  virtual void move(const MoveCommand& command, Deadline deadline, Completion<MoveDone> done) = 0;
  // Stops the robot; works while a move is pending, whose completion then gets Cancelled.
  virtual void stop(Deadline deadline, Completion<> done) = 0;
  // Latest RSI pose, safe to call from any thread; empty until the first packet.
  virtual std::optional<PoseSample> latest_pose() const = 0;
  virtual void mark_standstill_reference() = 0;
  virtual StandstillReport standstill_report() const = 0;
};

}  // namespace thermocell::drivers
