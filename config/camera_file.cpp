#include <yaml-cpp/yaml.h>

#include <fstream>
#include <opencv2/core.hpp>
#include <sstream>

#include "core/error.hpp"
#include "config/load.hpp"
#include "config/yaml_writer.hpp"
#include "reconstruction/geometry/frames.hpp"

namespace thermocell::config {
namespace fs = std::filesystem;

namespace {

bool is_opencv_file_storage(const fs::path& file) {
  std::ifstream in(file);
  std::string first;
  std::getline(in, first);
  return first.rfind("%YAML:1.0", 0) == 0 || first.rfind("%YAML 1.0", 0) == 0 || first.rfind("<?xml", 0) == 0;
}

double read_matrix_entry(const cv::Mat& m, int index, const fs::path& file, const char* key) {
  if (m.empty() || static_cast<int>(m.total()) <= index) {
    throw ConfigError(file, 0, 0, key, "missing or too small (OpenCV FileStorage layout)");
  }
  cv::Mat as_double;
  m.convertTo(as_double, CV_64F);
  const double v = as_double.at<double>(index);
  if (!std::isfinite(v)) throw ConfigError(file, 0, 0, key, "holds a value that is not a finite number");
  return v;
}

CameraIntrinsics load_opencv_intrinsics(const fs::path& file) {
  cv::FileStorage storage;
  try {
    storage.open(file.string(), cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw ConfigError(file, 0, 0, "", std::string("not a readable OpenCV FileStorage file: ") + e.what());
  }
  if (!storage.isOpened()) throw ConfigError(file, 0, 0, "", "cannot open as an OpenCV FileStorage file");
  cv::Mat k, distortion;
  storage["camera_matrix"] >> k;
  storage["distortion_coefficients"] >> distortion;
  CameraIntrinsics c;
  c.width_px = static_cast<int>(storage["image_width"]);
  c.height_px = static_cast<int>(storage["image_height"]);
  if (c.width_px <= 0 || c.height_px <= 0) {
    throw ConfigError(file, 0, 0, "image_width", "missing or not positive (OpenCV FileStorage layout)");
  }
  c.fx = read_matrix_entry(k, 0, file, "camera_matrix");
  c.skew = read_matrix_entry(k, 1, file, "camera_matrix");
  c.cx = read_matrix_entry(k, 2, file, "camera_matrix");
  c.fy = read_matrix_entry(k, 4, file, "camera_matrix");
  c.cy = read_matrix_entry(k, 5, file, "camera_matrix");
  if (c.fx <= 0 || c.fy <= 0) throw ConfigError(file, 0, 0, "camera_matrix", "focal lengths must be positive");
  c.k1 = read_matrix_entry(distortion, 0, file, "distortion_coefficients");
  c.k2 = read_matrix_entry(distortion, 1, file, "distortion_coefficients");
  c.p1 = read_matrix_entry(distortion, 2, file, "distortion_coefficients");
  c.p2 = read_matrix_entry(distortion, 3, file, "distortion_coefficients");
  c.k3 = distortion.total() > 4 ? read_matrix_entry(distortion, 4, file, "distortion_coefficients") : 0.0;
  return c;
}

}  // namespace

CameraIntrinsics load_thermocell_intrinsics(const fs::path& file);

CameraIntrinsics load_intrinsics(const fs::path& file) {
  if (is_opencv_file_storage(file)) return load_opencv_intrinsics(file);
  return load_thermocell_intrinsics(file);
}

void save_hand_eye(const fs::path& file, const Rigid3d& flange_from_cam, double standoff_mm,
                   const std::string& comment) {
  const KukaPose k = to_kuka(flange_from_cam);
  YAML::Emitter out;
  out.SetDoublePrecision(12);
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << "thermocell-hand-eye-v1";
  if (!comment.empty()) out << YAML::Key << "comment" << YAML::Value << comment;
  out << YAML::Key << "flange_from_cam" << YAML::Value << YAML::Flow << YAML::BeginSeq << k.x_mm << k.y_mm << k.z_mm
      << k.a_deg << k.b_deg << k.c_deg << YAML::EndSeq;
  if (standoff_mm > 0) out << YAML::Key << "standoff_mm" << YAML::Value << standoff_mm;
  out << YAML::EndMap;
  write_yaml_atomically(file, out);
}

void save_intrinsics(const fs::path& file, const CameraIntrinsics& c, double reprojection_error_px,
                     const std::string& comment) {
  YAML::Emitter out;
  out.SetDoublePrecision(12);
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << "thermocell-camera-v1";
  if (!comment.empty()) out << YAML::Key << "comment" << YAML::Value << comment;
  out << YAML::Key << "width_px" << YAML::Value << c.width_px;
  out << YAML::Key << "height_px" << YAML::Value << c.height_px;
  out << YAML::Key << "fx" << YAML::Value << c.fx;
  out << YAML::Key << "fy" << YAML::Value << c.fy;
  out << YAML::Key << "cx" << YAML::Value << c.cx;
  out << YAML::Key << "cy" << YAML::Value << c.cy;
  out << YAML::Key << "skew" << YAML::Value << c.skew;
  out << YAML::Key << "distortion" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "k1" << YAML::Value << c.k1 << YAML::Key << "k2" << YAML::Value << c.k2;
  out << YAML::Key << "p1" << YAML::Value << c.p1 << YAML::Key << "p2" << YAML::Value << c.p2;
  out << YAML::Key << "k3" << YAML::Value << c.k3 << YAML::EndMap;
  out << YAML::Key << "reprojection_error_px" << YAML::Value << reprojection_error_px;
  out << YAML::EndMap;
  write_yaml_atomically(file, out);
}

}  // namespace thermocell::config
