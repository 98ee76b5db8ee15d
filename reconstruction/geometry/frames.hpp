#pragma once

#include "reconstruction/geometry/rigid.hpp"

namespace thermocell {

// A KUKA frame as the controller shows it ($POS_ACT, E6POS without status/turn):
// millimetres and degrees, R = Rz(A) * Ry(B) * Rx(C) (KUKA System Software 8
// operating manual, "Cartesian coordinate systems"). Degrees exist only at this edge.
struct KukaPose {
  double x_mm = 0, y_mm = 0, z_mm = 0;
  double a_deg = 0, b_deg = 0, c_deg = 0;  // about z, y, x
};

Rigid3d from_kuka(const KukaPose& pose);

// A in (-180, 180], B in [-90, 90], C in (-180, 180]. At B = +-90 deg only A - C
// (B = +90) or A + C (B = -90) is defined; C is then set to 0 and A carries the
// rotation, as the KRC does.
KukaPose to_kuka(const Rigid3d& transform);

}  // namespace thermocell
