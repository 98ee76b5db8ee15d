#include "reconstruction/pipeline/field_io.hpp"

#include "core/durable_file.hpp"
#include "reconstruction/geometry/frames.hpp"
#include "reconstruction/lockin/tiff_header.hpp"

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
  // The header first: a file of another size or kind never reaches the decoder.
  const std::vector<TiffPage> pages = read_tiff_pages(file, 2);
  if (pages.size() != 1) throw std::runtime_error(file.string() + ": expected one image, the file holds more");
  require_tiff_pages(file, pages, static_cast<std::uint32_t>(camera.width_px), static_cast<std::uint32_t>(camera.height_px), 32, 3);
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

// Encoded in memory and written through write_atomically, so that a full disk or
// an I/O error is named by its errno and the image is on the disk (fsynced) once
// this returns; imwrite says only that it failed.
void write_float_tiff(const fs::path& file, const cv::Mat& image) {
  std::vector<std::uint8_t> encoded;
  if (!cv::imencode(".tiff", image, encoded)) throw std::runtime_error(file.string() + ": cannot encode the image as TIFF");
  write_atomically(file, std::string_view(reinterpret_cast<const char*>(encoded.data()), encoded.size()));
}

void write_field(const fs::path& dir, const FieldData& field) {
  fs::create_directories(dir);
  for (const LayerImages& layer : field.layers) {
    write_float_tiff(dir / ("amplitude_" + frequency_name(layer.frequency_hz) + ".tiff"), layer.amplitude);
    write_float_tiff(dir / ("phase_" + frequency_name(layer.frequency_hz) + ".tiff"), layer.phase);
  }
  // pose.json last: a field folder without it is incomplete and is not read.
  // Through write_atomically: a full disk is a StorageError naming the file, never a
  // pose.json cut short.
  write_atomically(dir / "pose.json", pose_json(field.field_id, field.camera).dump(2) + "\n");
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

namespace {

json read_json_file(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}

Eigen::Vector2d vector2(const json& j) { return {j.at(0).get<double>(), j.at(1).get<double>()}; }
Eigen::Vector3d vector3(const json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }

}  // namespace

void write_spots(const fs::path& dir, int field_id, const std::vector<SpotRecord>& spots) {
  json list = json::array();
  for (const SpotRecord& s : spots) {
    json o = {{"index", s.index},
              {"point_mm", {s.point_in_part.x(), s.point_in_part.y(), s.point_in_part.z()}},
              {"predicted_px", {s.predicted_px.x(), s.predicted_px.y()}},
              {"found", s.found}};
    if (s.found) {
      o["pixel"] = {s.pixel.x(), s.pixel.y()};
      o["ncc"] = s.ncc;
      o["peak_snr"] = s.peak_snr;
    } else {
      o["reason"] = s.reason;
    }
    list.push_back(std::move(o));
  }
  write_atomically(dir / "spots.json", json{{"field_id", field_id}, {"spots", list}}.dump(2) + "\n");
}

std::vector<SpotRecord> read_spots(const fs::path& dir) {
  const fs::path file = dir / "spots.json";
  const json doc = read_json_file(file);
  std::vector<SpotRecord> spots;
  std::size_t i = 0;
  try {
    for (const json& s : doc.at("spots")) {
      SpotRecord r;
      r.index = s.at("index").get<int>();
      r.point_in_part = vector3(s.at("point_mm"));
      r.predicted_px = vector2(s.at("predicted_px"));
      r.found = s.at("found").get<bool>();
      if (r.found) {
        r.pixel = vector2(s.at("pixel"));
        r.ncc = s.value("ncc", 0.0);
        r.peak_snr = s.value("peak_snr", 0.0);
      } else {
        r.reason = s.value("reason", "");
      }
      spots.push_back(std::move(r));
      ++i;
    }
  } catch (const json::exception& e) {
    throw std::runtime_error(file.string() + ": spots[" + std::to_string(i) + "]: " + e.what());
  }
  return spots;
}

void write_robot_pose(const fs::path& dir, const RobotPoseRecord& pose) {
  const KukaPose flange = to_kuka(pose.base_from_tool_actual);
  write_atomically(dir / "robot_pose.json",
                   json{{"field_id", pose.field_id},
                        {"cam_from_part", matrix_json(pose.cam_from_part)},
                        {"base_from_tool_actual_kuka", {flange.x_mm, flange.y_mm, flange.z_mm, flange.a_deg, flange.b_deg, flange.c_deg}},
                        {"in_position_s", pose.in_position_s}}
                           .dump(2) + "\n");
}

RobotPoseRecord read_robot_pose(const fs::path& dir) {
  const fs::path file = dir / "robot_pose.json";
  const json doc = read_json_file(file);
  try {
    RobotPoseRecord r;
    r.field_id = doc.at("field_id").get<int>();
    r.cam_from_part = matrix_from_json(doc.at("cam_from_part"));
    const json& k = doc.at("base_from_tool_actual_kuka");
    r.base_from_tool_actual = from_kuka({k.at(0).get<double>(), k.at(1).get<double>(), k.at(2).get<double>(),
                                         k.at(3).get<double>(), k.at(4).get<double>(), k.at(5).get<double>()});
    r.in_position_s = doc.value("in_position_s", 0.0);
    return r;
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}

void write_truth(const fs::path& dir, int field_id, const Rigid3d& cam_from_part) {
  write_atomically(dir / "truth.json", json{{"field_id", field_id}, {"cam_from_part", matrix_json(cam_from_part)},
                                            {"note", "the simulator's true camera pose (dry run)"}}
                                           .dump(2) + "\n");
}

std::optional<Rigid3d> read_truth(const fs::path& dir) {
  const fs::path file = dir / "truth.json";
  if (!fs::exists(file)) return std::nullopt;
  const json doc = read_json_file(file);
  try {
    return matrix_from_json(doc.at("cam_from_part"));
  } catch (const std::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}

bool pose_reconstructed(const fs::path& dir) { return read_json_file(dir / "pose.json").contains("method"); }

void write_pose(const fs::path& dir, const json& pose) { write_atomically(dir / "pose.json", pose.dump(2) + "\n"); }

}  // namespace thermocell
