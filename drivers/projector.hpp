#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/device.hpp"

namespace thermocell::drivers {

struct AlignmentReport {
  double residual_mm = 0;  // of the projector's fit to the reflector targets on the jig
  bool within_limit = false;
  std::string projector;  // of a bank: the one reported (the first beyond its limit, or the worst)
};

class Projector : public Device {
 public:
  virtual void check_alignment(Deadline deadline, Completion<AlignmentReport> done) = 0;
  // One reference point as the configured mark (circle or cross).
  virtual void project_point(const Eigen::Vector3d& point_in_part, Deadline deadline, Completion<> done) = 0;
  // Lines on the part (found defects' outlines), in place of whatever was lit: a
  // blank first, then each polyline as given (open; repeat the first point to close
  // it). A refusal on the way blanks, so that no figure stays half drawn.
  virtual void project_polylines(const std::vector<std::vector<Eigen::Vector3d>>& polylines_in_part, Deadline deadline,
                                 Completion<> done) = 0;
  virtual void blank(Deadline deadline, Completion<> done) = 0;

  // The projector of the cell called `name` (config::ProjectorConfig::name), which
  // draws the reference points a plan assigns to it; nullptr when there is none. A
  // projector on its own draws every point: it is every member of itself.
  virtual Projector* member(std::string_view name) {
    static_cast<void>(name);
    return this;
  }
};

}  // namespace thermocell::drivers
