#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "reconstruction/texture.hpp"

// A measured field on disk (ARCHITECTURE.md "Job directory", fields/<n>/):
//   pose.json          {"field_id": n, "cam_from_part": 4x4 rows (mm), "camera": {width_px, height_px,
//                       fx, fy, cx, cy, skew, distortion: [k1, k2, p1, p2, k3]}}
//   amplitude_<f>.tiff, phase_<f>.tiff   32-bit float, one pair per lock-in frequency f in Hz
//                                        as the shortest decimal ("0.4", "0.05")
// Files are written to a temporary name and renamed.
namespace thermocell {

// A lock-in frequency as the file names write it: the shortest decimal ("0.4", "0.05").
std::string frequency_name(double frequency_hz);
void write_field(const std::filesystem::path& dir, const FieldData& field);
// pose.json's document; callers may add keys (the readers ignore what they do not know).
nlohmann::json pose_json(int field_id, const ViewCamera& camera);
// A transform as four rows of four numbers, and back (from_matrix's checks; throws on bad input).
nlohmann::json matrix_json(const Rigid3d& transform);
Rigid3d matrix_from_json(const nlohmann::json& rows);
// A 32-bit float TIFF written under a temporary name and renamed.
void write_float_tiff(const std::filesystem::path& file, const cv::Mat& image);
// Throws std::runtime_error naming the file and what is wrong.
FieldData read_field(const std::filesystem::path& dir);
// Every sub-folder of `fields_dir` holding a pose.json, in field-id order.
std::vector<FieldData> read_fields(const std::filesystem::path& fields_dir);

}  // namespace thermocell
