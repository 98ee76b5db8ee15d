#pragma once

#include <Eigen/Core>
#include <vector>

#include "drivers/device.hpp"

namespace thermocell::drivers {

struct AlignmentReport {
  double residual_mm = 0;  // of the projector's fit to the reflector targets on the jig
  bool within_limit = false;
};

class Projector : public Device {
 public:
  virtual void check_alignment(Deadline deadline, Completion<AlignmentReport> done) = 0;
  // One reference point as the configured mark (circle or cross).
  virtual void project_point(const Eigen::Vector3d& point_in_part, Deadline deadline, Completion<> done) = 0;
  // A closed outline, for showing a found defect on the part.
  virtual void project_polyline(const std::vector<Eigen::Vector3d>& points_in_part, Deadline deadline,
                                Completion<> done) = 0;
  virtual void blank(Deadline deadline, Completion<> done) = 0;
};

}  // namespace thermocell::drivers
