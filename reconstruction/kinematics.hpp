#pragma once

#include "reconstruction/rigid.hpp"

namespace thermocell {

// The camera in the base (part) frame from the robot's kinematic chain
// (ARCHITECTURE.md "Pose of the camera"; the seed thesis' B_T_C = B_T_R R_T_F F_T_C).
Rigid3d base_from_cam_by_robot(const Rigid3d& base_from_robroot, const Rigid3d& robroot_from_flange,
                               const Rigid3d& flange_from_cam);

// The same with an external axis (linear track, turntable): the robot root moves
// in the world frame, and the base is known in the world frame.
Rigid3d base_from_cam_by_robot(const Rigid3d& base_from_world, const Rigid3d& world_from_robroot,
                               const Rigid3d& robroot_from_flange, const Rigid3d& flange_from_cam);

}  // namespace thermocell
