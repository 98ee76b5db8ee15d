#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

// Laser reference spots in IR frames: background subtraction, normalised
// cross-correlation with a Gaussian template, then sub-pixel position by an
// elliptical 2D Gaussian fit (heat spreads faster along the fibres, so spots are
// ellipses), with NCC peak interpolation as the fallback.
namespace thermocell {

struct SpotOptions {
  std::optional<Eigen::Vector2d> predicted_px;  // from the robot pose, when known
  double search_radius_px = 0;                  // around the prediction; 0: the whole frame
  double template_sigma_px = 1.5;
  double min_ncc = 0.5;
  double min_peak_snr = 5;
  double saturation_level = 65535;  // in the frame's own counts
  // A second peak at least this fraction of the first one's height is a
  // competitor (a reflection on the tool side): the frame is refused.
  double competing_peak_ratio = 0.5;

  // Throws std::invalid_argument naming the member (they are set in code).
  void check() const;
};

struct Spot {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // of pixel, px^2
  double peak_snr = 0;     // fitted peak height over the background noise
  double ncc = 0;          // template correlation at the peak
  double amplitude = 0;    // peak height, counts above background
  double sigma_major_px = 0;
  double sigma_minor_px = 0;
  double angle_rad = 0;    // of the major axis from +u towards +v
  bool gaussian_fit = false;  // false: NCC peak interpolation
};

enum class SpotRejection { None, NoSpot, CompetingPeaks, Saturated, AtBorder };
std::string_view to_string(SpotRejection rejection);

struct SpotDetection {
  bool found = false;
  SpotRejection rejection = SpotRejection::None;
  std::string reason;
  Spot spot;
};

// `frame` and `background`: one channel, 16-bit or float; `background` may be empty
// (the frame's median in the search region is used instead).
SpotDetection detect_spot(const cv::Mat& frame, const cv::Mat& background, const SpotOptions& options);

// Several spots in one frame, each expected near its predicted pixel: every spot is
// searched within `max_distance_px` of its prediction and no closer than halfway
// to a neighbour's, so neighbours are not mistaken for competitors.
struct ExpectedSpot {
  int id = 0;
  Eigen::Vector2d predicted_px = Eigen::Vector2d::Zero();
};
struct AssignedSpot {
  int id = 0;
  SpotDetection detection;
};
std::vector<AssignedSpot> detect_spots(const cv::Mat& frame, const cv::Mat& background,
                                       const std::vector<ExpectedSpot>& expected, const SpotOptions& options,
                                       double max_distance_px);

}  // namespace thermocell
