#pragma once

#include <opencv2/core.hpp>

#include <string>

#include "reconstruction/mesh/mesh_io.hpp"

// Images for people (the live page, the report): a float image through a colour
// map to an 8-bit RGB PNG, NaN grey as on the model.
namespace thermocell {

// The 8-bit BGR picture of a CV_32FC1 image through `map`.
cv::Mat color_image(const cv::Mat& image, const ColorMap& map);
// A picture's PNG file bytes. Throws std::runtime_error when OpenCV cannot encode it.
std::string png_bytes(const cv::Mat& bgr);
// color_image as a PNG.
std::string color_png(const cv::Mat& image, const ColorMap& map);

// A sequential map over the image's 1st to 99th percentile of finite values, so
// that a few hot or dead pixels do not take the whole range.
ColorMap percentile_colors(const cv::Mat& image);
// A phase image against its own median, symmetric: the map for one field's phase.
// `image` is changed to the difference, in degrees.
ColorMap centred_phase_colors(cv::Mat& phase_rad);

}  // namespace thermocell
