#include "reconstruction/model/image_png.hpp"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "reconstruction/model/model_export.hpp"

namespace thermocell {
namespace {

std::vector<float> finite_values(const cv::Mat& image) {
  std::vector<float> values;
  values.reserve(image.total());
  for (int y = 0; y < image.rows; ++y) {
    const float* row = image.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      if (std::isfinite(row[x])) values.push_back(row[x]);
    }
  }
  return values;
}

float quantile(std::vector<float>& values, double q) {
  const auto at = values.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), at, values.end());
  return *at;
}

}  // namespace

cv::Mat color_image(const cv::Mat& image, const ColorMap& map) {
  CV_Assert(image.type() == CV_32FC1);
  cv::Mat bgr(image.rows, image.cols, CV_8UC3);
  for (int y = 0; y < image.rows; ++y) {
    const float* in = image.ptr<float>(y);
    auto* out = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < image.cols; ++x) {
      const Rgb c = map(in[x]);
      out[x] = {c[2], c[1], c[0]};
    }
  }
  return bgr;
}

std::string png_bytes(const cv::Mat& bgr) {
  std::vector<unsigned char> bytes;
  // Level 1: a live image is sent a few times a second, its size matters less than its latency.
  if (!cv::imencode(".png", bgr, bytes, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    throw std::runtime_error("PNG encoding failed for a " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) + " image");
  }
  return {bytes.begin(), bytes.end()};
}

std::string color_png(const cv::Mat& image, const ColorMap& map) { return png_bytes(color_image(image, map)); }

ColorMap percentile_colors(const cv::Mat& image) {
  ColorMap map;
  std::vector<float> values = finite_values(image);
  if (values.empty()) return map;
  map.min = quantile(values, 0.01);
  map.max = quantile(values, 0.99);
  if (map.max <= map.min) map.max = map.min + 1e-3f;
  return map;
}

ColorMap centred_phase_colors(cv::Mat& phase_rad) {
  std::vector<float> values = finite_values(phase_rad);
  if (values.empty()) return contrast_colors(0);
  const float centre = quantile(values, 0.5);
  std::vector<float> deviations;
  deviations.reserve(values.size());
  for (int y = 0; y < phase_rad.rows; ++y) {
    float* row = phase_rad.ptr<float>(y);
    for (int x = 0; x < phase_rad.cols; ++x) {
      row[x] = static_cast<float>(std::remainder(row[x] - centre, 2 * M_PI) * 180 / M_PI);
      if (std::isfinite(row[x])) deviations.push_back(std::abs(row[x]));
    }
  }
  // A field's phase varies with the lamps' pattern far more than with noise: its
  // own spread (the 99th percentile of |deviation|) sets the range, not its noise.
  ColorMap map = contrast_colors(0);
  const float spread = deviations.empty() ? 0 : quantile(deviations, 0.99);
  if (spread > map.max) {
    map.min = -spread;
    map.max = spread;
  }
  return map;
}

}  // namespace thermocell
