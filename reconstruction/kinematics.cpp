#include "reconstruction/kinematics.hpp"

namespace thermocell {

Rigid3d base_from_cam_by_robot(const Rigid3d& base_from_robroot, const Rigid3d& robroot_from_flange,
                               const Rigid3d& flange_from_cam) {
  return base_from_robroot * robroot_from_flange * flange_from_cam;
}

Rigid3d base_from_cam_by_robot(const Rigid3d& base_from_world, const Rigid3d& world_from_robroot,
                               const Rigid3d& robroot_from_flange, const Rigid3d& flange_from_cam) {
  return base_from_world * world_from_robroot * robroot_from_flange * flange_from_cam;
}

}  // namespace thermocell
