#include "reconstruction/camera/handeye.hpp"

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include <cmath>
#include <numbers>

#include "core/enum_names.hpp"
#include "reconstruction/geometry/geometry.hpp"

namespace thermocell {
namespace {

// Pairs whose rotation is smaller than this carry no information about the axis.
constexpr double kMinPairRotationRad = 2.0 * std::numbers::pi / 180.0;

// Tsai & Lenz' modified Rodrigues vector 2 sin(theta / 2) * axis.
Eigen::Vector3d modified_rodrigues(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return 2 * std::sin(aa.angle() / 2) * aa.axis();
}

HandEyeResult tsai_lenz(const std::vector<HandEyeStation>& stations) {
  HandEyeResult out;
  std::vector<Rigid3d> a_motions;
  std::vector<Rigid3d> b_motions;
  for (std::size_t i = 0; i < stations.size(); ++i) {
    for (std::size_t j = i + 1; j < stations.size(); ++j) {
      const Rigid3d a = stations[j].base_from_flange.inverse() * stations[i].base_from_flange;
      const Rigid3d b = stations[j].cam_from_target * stations[i].cam_from_target.inverse();
      if (Eigen::AngleAxisd(a.rotation()).angle() < kMinPairRotationRad) continue;
      a_motions.push_back(a);
      b_motions.push_back(b);
    }
  }
  if (a_motions.size() < 2) {
    out.failure = "hand-eye needs at least two station pairs that rotate by 2 deg or more";
    return out;
  }
  // Rotation (paper, eq. 12): skew(Pa + Pb) Px' = Pb - Pa.
  const auto m = static_cast<Eigen::Index>(a_motions.size());
  Eigen::MatrixXd lhs(3 * m, 3);
  Eigen::VectorXd rhs(3 * m);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Eigen::Vector3d pa = modified_rodrigues(a_motions[k].rotation_matrix());
    const Eigen::Vector3d pb = modified_rodrigues(b_motions[k].rotation_matrix());
    lhs.block<3, 3>(3 * k, 0) = skew(pa + pb);
    rhs.segment<3>(3 * k) = pb - pa;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> rotation_svd(lhs, Eigen::ComputeThinU | Eigen::ComputeThinV);
  if (rotation_svd.singularValues()(2) < 1e-9 * rotation_svd.singularValues()(0)) {
    out.failure = "hand-eye is degenerate: the station rotations are about parallel axes";
    return out;
  }
  const Eigen::Vector3d px_prime = rotation_svd.solve(rhs);
  const Eigen::Vector3d px = 2 * px_prime / std::sqrt(1 + px_prime.squaredNorm());
  const double px2 = px.squaredNorm();
  const Eigen::Matrix3d rx = (1 - px2 / 2) * Eigen::Matrix3d::Identity() +
                             0.5 * (px * px.transpose() + std::sqrt(4 - px2) * skew(px));
  // Translation (paper, eq. 15): (Ra - I) tx = Rx tb - ta.
  Eigen::MatrixXd tl(3 * m, 3);
  Eigen::VectorXd tr(3 * m);
  for (Eigen::Index k = 0; k < m; ++k) {
    tl.block<3, 3>(3 * k, 0) = a_motions[k].rotation_matrix() - Eigen::Matrix3d::Identity();
    tr.segment<3>(3 * k) = rx * b_motions[k].translation() - a_motions[k].translation();
  }
  const Eigen::Vector3d tx = tl.colPivHouseholderQr().solve(tr);
  out.ok = true;
  out.flange_from_cam = Rigid3d(rx, tx);
  return out;
}

HandEyeResult opencv_hand_eye(const std::vector<HandEyeStation>& stations, cv::HandEyeCalibrationMethod method) {
  HandEyeResult out;
  std::vector<cv::Mat> r_gripper2base, t_gripper2base, r_target2cam, t_target2cam;
  for (const auto& s : stations) {
    // Each cv::Mat gets its own buffer: eigen2cv into a reused Mat would overwrite
    // the data of the one already pushed.
    cv::Mat r_g, t_g, r_t, t_t;
    cv::eigen2cv(Eigen::Matrix3d(s.base_from_flange.rotation_matrix()), r_g);
    cv::eigen2cv(Eigen::Vector3d(s.base_from_flange.translation()), t_g);
    cv::eigen2cv(Eigen::Matrix3d(s.cam_from_target.rotation_matrix()), r_t);
    cv::eigen2cv(Eigen::Vector3d(s.cam_from_target.translation()), t_t);
    r_gripper2base.push_back(r_g);
    t_gripper2base.push_back(t_g);
    r_target2cam.push_back(r_t);
    t_target2cam.push_back(t_t);
  }
  cv::Mat r_cam2gripper, t_cam2gripper;
  try {
    cv::calibrateHandEye(r_gripper2base, t_gripper2base, r_target2cam, t_target2cam, r_cam2gripper, t_cam2gripper,
                         method);
  } catch (const cv::Exception& e) {
    out.failure = std::string("OpenCV calibrateHandEye failed: ") + e.what();
    return out;
  }
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  cv::cv2eigen(r_cam2gripper, r);
  cv::cv2eigen(t_cam2gripper, t);
  if (!r.allFinite() || !t.allFinite()) {
    out.failure = "OpenCV calibrateHandEye returned no finite solution";
    return out;
  }
  out.ok = true;
  out.flange_from_cam = Rigid3d(r, t);
  return out;
}

}  // namespace

constexpr std::string_view kHandEyeMethodNames[] = {"tsai_lenz",     "opencv_tsai",    "opencv_park",
                                                    "opencv_horaud", "opencv_andreff", "opencv_daniilidis"};

std::string_view to_string(HandEyeMethod method) {
  return name_at(kHandEyeMethodNames, method);
}

HandEyeResult hand_eye_residuals(const std::vector<HandEyeStation>& stations, const Rigid3d& flange_from_cam) {
  HandEyeResult out;
  out.ok = true;
  out.flange_from_cam = flange_from_cam;
  std::vector<Rigid3d> targets;
  Eigen::Vector3d mean_t = Eigen::Vector3d::Zero();
  Eigen::Matrix4d quaternion_scatter = Eigen::Matrix4d::Zero();
  for (const auto& s : stations) {
    targets.push_back(s.base_from_flange * flange_from_cam * s.cam_from_target);
    mean_t += targets.back().translation();
    const Eigen::Vector4d q = targets.back().rotation().coeffs();
    quaternion_scatter += q * q.transpose();
  }
  mean_t /= static_cast<double>(targets.size());
  // Mean rotation: principal eigenvector of the quaternion scatter (Markley et al. 2007).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(quaternion_scatter);
  const Eigen::Vector4d q = eig.eigenvectors().col(3);
  out.base_from_target = Rigid3d(Eigen::Quaterniond(q(3), q(0), q(1), q(2)), mean_t);
  double sum_t = 0, sum_r = 0;
  for (const auto& t : targets) {
    sum_t += (t.translation() - mean_t).squaredNorm();
    const double angle = rotation_angle_between(t, out.base_from_target);
    sum_r += angle * angle;
  }
  const double n = static_cast<double>(targets.size());
  out.rms_translation_mm = std::sqrt(sum_t / n);
  out.rms_rotation_deg = std::sqrt(sum_r / n) * 180.0 / std::numbers::pi;
  return out;
}

HandEyeResult calibrate_hand_eye(const std::vector<HandEyeStation>& stations, HandEyeMethod method) {
  if (stations.size() < 3) {
    HandEyeResult out;
    out.failure = "hand-eye needs at least 3 stations, got " + std::to_string(stations.size());
    return out;
  }
  HandEyeResult solved;
  switch (method) {
    case HandEyeMethod::TsaiLenz: solved = tsai_lenz(stations); break;
    case HandEyeMethod::OpenCvTsai: solved = opencv_hand_eye(stations, cv::CALIB_HAND_EYE_TSAI); break;
    case HandEyeMethod::OpenCvPark: solved = opencv_hand_eye(stations, cv::CALIB_HAND_EYE_PARK); break;
    case HandEyeMethod::OpenCvHoraud: solved = opencv_hand_eye(stations, cv::CALIB_HAND_EYE_HORAUD); break;
    case HandEyeMethod::OpenCvAndreff: solved = opencv_hand_eye(stations, cv::CALIB_HAND_EYE_ANDREFF); break;
    case HandEyeMethod::OpenCvDaniilidis: solved = opencv_hand_eye(stations, cv::CALIB_HAND_EYE_DANIILIDIS); break;
  }
  if (!solved.ok) return solved;
  return hand_eye_residuals(stations, solved.flange_from_cam);
}

}  // namespace thermocell
