#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "reconstruction/geometry/rigid.hpp"

namespace thermocell {

// One robot station of a hand-eye calibration: where the flange was and where the
// camera saw the calibration target from there.
struct HandEyeStation {
  Rigid3d base_from_flange;
  Rigid3d cam_from_target;
};

enum class HandEyeMethod {
  TsaiLenz,  // ours: Tsai & Lenz, IEEE Trans. Robotics and Automation 5(3), 1989
  OpenCvTsai,
  OpenCvPark,
  OpenCvHoraud,
  OpenCvAndreff,
  OpenCvDaniilidis,
};
std::string_view to_string(HandEyeMethod method);

struct HandEyeResult {
  bool ok = false;
  std::string failure;
  Rigid3d flange_from_cam;
  // The target is fixed in the base, so base_from_flange * flange_from_cam *
  // cam_from_target must be the same at every station; its spread is the residual.
  Rigid3d base_from_target;
  double rms_translation_mm = 0;
  double rms_rotation_deg = 0;
};

// Solves A X = X B over every pair of stations (A: flange motion, B: camera motion).
// Needs 3 stations at least, with rotations about non-parallel axes between them.
HandEyeResult calibrate_hand_eye(const std::vector<HandEyeStation>& stations, HandEyeMethod method);

// The spread of base_from_target over the stations for a given flange_from_cam.
HandEyeResult hand_eye_residuals(const std::vector<HandEyeStation>& stations, const Rigid3d& flange_from_cam);

}  // namespace thermocell
