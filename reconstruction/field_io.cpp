#include "reconstruction/field_io.hpp"

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

namespace thermocell {
namespace fs = std::filesystem;
using nlohmann::json;

std::string frequency_name(double f) {
  std::ostringstream s;
  s << f;
  return s.str();
}

namespace {

cv::Mat read_tiff(const fs::path& file, const CameraIntrinsics& camera) {
  cv::Mat image = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  if (image.empty()) throw std::runtime_error(file.string() + ": cannot read the image");
  if (image.type() != CV_32FC1) throw std::runtime_error(file.string() + ": expected a 32-bit float one-channel TIFF");
  if (image.cols != camera.width_px || image.rows != camera.height_px) {
    throw std::runtime_error(file.string() + ": " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                             " pixels, the camera in pose.json has " + std::to_string(camera.width_px) + "x" +
                             std::to_string(camera.height_px));
  }
  return image;
}

}  // namespace

void write_float_tiff(const fs::path& file, const cv::Mat& image) {
  const fs::path temporary = file.string() + ".tmp.tiff";
  if (!cv::imwrite(temporary.string(), image)) throw std::runtime_error(temporary.string() + ": cannot write");
  fs::rename(temporary, file);
}

void write_field(const fs::path& dir, const FieldData& field) {
  fs::create_directories(dir);
  for (const LayerImages& layer : field.layers) {
    write_float_tiff(dir / ("amplitude_" + frequency_name(layer.frequency_hz) + ".tiff"), layer.amplitude);
    write_float_tiff(dir / ("phase_" + frequency_name(layer.frequency_hz) + ".tiff"), layer.phase);
  }
  // pose.json last: a field folder without it is incomplete and is not read.
  const fs::path temporary = dir / "pose.json.tmp";
  std::ofstream(temporary) << pose_json(field.field_id, field.camera).dump(2) << "\n";
  fs::rename(temporary, dir / "pose.json");
}

json matrix_json(const Rigid3d& transform) {
  const Eigen::Matrix4d m = transform.matrix();
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

Rigid3d matrix_from_json(const json& rows) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    for (int k = 0; k < 4; ++k) m(r, k) = rows.at(r).at(k).get<double>();
  }
  return Rigid3d::from_matrix(m);
}

json pose_json(int field_id, const ViewCamera& camera) {
  const CameraIntrinsics& c = camera.intrinsics;
  json pose;
  pose["field_id"] = field_id;
  pose["cam_from_part"] = matrix_json(camera.cam_from_part);
  pose["camera"] = {{"width_px", c.width_px}, {"height_px", c.height_px}, {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx},
                    {"cy", c.cy}, {"skew", c.skew}, {"distortion", {c.k1, c.k2, c.p1, c.p2, c.k3}}};
  return pose;
}

FieldData read_field(const fs::path& dir) {
  const fs::path file = dir / "pose.json";
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open");
  FieldData field;
  try {
    const json pose = json::parse(in);
    field.field_id = pose.at("field_id").get<int>();
    field.camera.cam_from_part = matrix_from_json(pose.at("cam_from_part"));
    const json& c = pose.at("camera");
    CameraIntrinsics& k = field.camera.intrinsics;
    k.width_px = c.at("width_px").get<int>();
    k.height_px = c.at("height_px").get<int>();
    k.fx = c.at("fx").get<double>();
    k.fy = c.at("fy").get<double>();
    k.cx = c.at("cx").get<double>();
    k.cy = c.at("cy").get<double>();
    k.skew = c.value("skew", 0.0);
    const json& d = c.at("distortion");
    k.k1 = d.at(0).get<double>();
    k.k2 = d.at(1).get<double>();
    k.p1 = d.at(2).get<double>();
    k.p2 = d.at(3).get<double>();
    k.k3 = d.at(4).get<double>();
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("amplitude_", 0) != 0 || entry.path().extension() != ".tiff") continue;
    const std::string f = name.substr(10, name.size() - 10 - 5);
    LayerImages layer;
    try {
      layer.frequency_hz = std::stod(f);
    } catch (const std::exception&) {
      throw std::runtime_error(entry.path().string() + ": no frequency in the file name");
    }
    layer.amplitude = read_tiff(entry.path(), field.camera.intrinsics);
    layer.phase = read_tiff(dir / ("phase_" + f + ".tiff"), field.camera.intrinsics);
    field.layers.push_back(layer);
  }
  if (field.layers.empty()) throw std::runtime_error(dir.string() + ": no amplitude_<f>.tiff images");
  std::sort(field.layers.begin(), field.layers.end(), [](const auto& a, const auto& b) { return a.frequency_hz > b.frequency_hz; });
  return field;
}

std::vector<FieldData> read_fields(const fs::path& fields_dir) {
  if (!fs::is_directory(fields_dir)) throw std::runtime_error(fields_dir.string() + ": no such folder");
  std::vector<FieldData> fields;
  for (const auto& entry : fs::directory_iterator(fields_dir)) {
    if (entry.is_directory() && fs::exists(entry.path() / "pose.json")) fields.push_back(read_field(entry.path()));
  }
  std::sort(fields.begin(), fields.end(), [](const auto& a, const auto& b) { return a.field_id < b.field_id; });
  return fields;
}

}  // namespace thermocell
