#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/core.hpp>
#include <random>

// Laser spots as the sensor integrates them: an elliptical Gaussian of peak height
// `amplitude`, averaged over each pixel's area (8 x 8 sub-samples), on a flat
// background with Gaussian noise. For the spot tests and tools/bench spots.
namespace thermocell::test {

struct SpotSpec {
  double u = 0, v = 0;  // centre, px
  double sigma_major = 1.5, sigma_minor = 1.5;
  double angle_rad = 0;
  double amplitude = 1000;
};

inline void add_spot(cv::Mat& image, const SpotSpec& s) {
  const Eigen::Matrix2d r = Eigen::Rotation2Dd(s.angle_rad).toRotationMatrix();
  const Eigen::Matrix2d info =
      (r * Eigen::Vector2d(s.sigma_major * s.sigma_major, s.sigma_minor * s.sigma_minor).asDiagonal() * r.transpose())
          .inverse();
  const int reach = static_cast<int>(std::ceil(5 * s.sigma_major)) + 1;
  constexpr int kSub = 8;
  for (int v = static_cast<int>(s.v) - reach; v <= static_cast<int>(s.v) + reach; ++v) {
    for (int u = static_cast<int>(s.u) - reach; u <= static_cast<int>(s.u) + reach; ++u) {
      if (u < 0 || v < 0 || u >= image.cols || v >= image.rows) continue;
      double sum = 0;
      for (int a = 0; a < kSub; ++a) {
        for (int b = 0; b < kSub; ++b) {
          const Eigen::Vector2d d(u - 0.5 + (a + 0.5) / kSub - s.u, v - 0.5 + (b + 0.5) / kSub - s.v);
          sum += std::exp(-0.5 * d.dot(info * d));
        }
      }
      image.at<float>(v, u) += static_cast<float>(s.amplitude * sum / (kSub * kSub));
    }
  }
}

inline cv::Mat noisy_background(int width, int height, double level, double noise, std::mt19937_64& rng) {
  cv::Mat image(height, width, CV_32F);
  std::normal_distribution<double> n(0, noise);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) image.at<float>(v, u) = static_cast<float>(level + (noise > 0 ? n(rng) : 0.0));
  }
  return image;
}

}  // namespace thermocell::test
