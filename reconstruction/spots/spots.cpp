#include "reconstruction/spots/spots.hpp"

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

#include "core/enum_names.hpp"

namespace thermocell {
namespace {

std::string format_px(const Eigen::Vector2d& p) {
  std::ostringstream s;
  s.precision(1);
  s << std::fixed << "(" << p.x() << ", " << p.y() << ")";
  return s.str();
}

double median_of(std::vector<float> values) {
  if (values.empty()) return 0;
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

// Robust noise of a background-subtracted region: 1.4826 * median absolute deviation.
double robust_sigma(const cv::Mat& region) {
  std::vector<float> values(region.begin<float>(), region.end<float>());
  const double m = median_of(values);
  for (auto& v : values) v = static_cast<float>(std::abs(v - m));
  return 1.4826 * median_of(values);
}

// Levels the search region of `diff` (whole image, float): a robust least-squares
// plane over the region, refitted without the pixels beyond 3 sigma of the first
// fit (the spot, a bad pixel), subtracted from the whole image. A part cooling
// after a lamp run cools faster where the lamps heated more, so the change since
// the background frame is a slope across the region, not only a level.
void subtract_plane(cv::Mat& diff, const cv::Rect& region) {
  std::vector<float> residual;
  Eigen::Vector3d plane = Eigen::Vector3d::Zero();  // a + b (u - u0) + c (v - v0)
  const double u0 = region.x + region.width / 2.0, v0 = region.y + region.height / 2.0;
  double limit = std::numeric_limits<double>::infinity();
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (int v = region.y; v < region.y + region.height; ++v) {
      const float* row = diff.ptr<float>(v);
      for (int u = region.x; u < region.x + region.width; ++u) {
        const Eigen::Vector3d x(1, u - u0, v - v0);
        if (std::abs(row[u] - plane.dot(x)) > limit) continue;
        normal += x * x.transpose();
        rhs += x * row[u];
      }
    }
    plane = normal.ldlt().solve(rhs);
    if (!plane.allFinite()) return;
    residual.clear();
    for (int v = region.y; v < region.y + region.height; ++v) {
      const float* row = diff.ptr<float>(v);
      for (int u = region.x; u < region.x + region.width; ++u) {
        residual.push_back(static_cast<float>(row[u] - plane.dot(Eigen::Vector3d(1, u - u0, v - v0))));
      }
    }
    limit = 3 * std::max(robust_sigma(cv::Mat(residual, false)), 1e-6);
  }
  for (int v = 0; v < diff.rows; ++v) {
    float* row = diff.ptr<float>(v);
    for (int u = 0; u < diff.cols; ++u) row[u] -= static_cast<float>(plane.dot(Eigen::Vector3d(1, u - u0, v - v0)));
  }
}

// The elliptical Gaussian as a pixel sees it: the spot's covariance plus the
// pixel's own box (variance 1/12 per axis), peak height A above a local offset.
struct GaussianModel {
  // amplitude, u0, v0, log sigma1, log sigma2, angle, offset
  Eigen::Matrix<double, 7, 1> p;

  Eigen::Matrix2d spot_covariance() const {
    const double s1 = std::exp(p(3)), s2 = std::exp(p(4));
    const Eigen::Matrix2d r = Eigen::Rotation2Dd(p(5)).toRotationMatrix();
    return r * Eigen::Vector2d(s1 * s1, s2 * s2).asDiagonal() * r.transpose();
  }
  double value(double u, double v, const Eigen::Matrix2d& information) const {
    const Eigen::Vector2d d(u - p(1), v - p(2));
    return p(6) + p(0) * std::exp(-0.5 * d.dot(information * d));
  }
};

Eigen::Matrix2d pixel_information(const GaussianModel& m) {
  return (m.spot_covariance() + Eigen::Matrix2d::Identity() / 12.0).inverse();
}

struct FitResult {
  bool ok = false;
  GaussianModel model;
  Eigen::Matrix2d position_covariance = Eigen::Matrix2d::Zero();
};

FitResult fit_gaussian(const cv::Mat& diff, const cv::Rect& window, GaussianModel start, double sigma_noise) {
  std::vector<Eigen::Vector3d> samples;  // u, v, value
  for (int v = window.y; v < window.y + window.height; ++v) {
    for (int u = window.x; u < window.x + window.width; ++u) samples.emplace_back(u, v, diff.at<float>(v, u));
  }
  const auto residuals = [&](const GaussianModel& m, Eigen::VectorXd& r) {
    const Eigen::Matrix2d info = pixel_information(m);
    r.resize(static_cast<Eigen::Index>(samples.size()));
    for (std::size_t i = 0; i < samples.size(); ++i) {
      r(static_cast<Eigen::Index>(i)) = m.value(samples[i].x(), samples[i].y(), info) - samples[i].z();
    }
  };
  GaussianModel m = start;
  Eigen::VectorXd r, r_step;
  residuals(m, r);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  Eigen::MatrixXd j(static_cast<Eigen::Index>(samples.size()), 7);
  // Central differences: seven parameters, a few hundred pixels.
  const auto jacobian_at = [&](const GaussianModel& at) {
    Eigen::VectorXd rp, rm;
    for (int k = 0; k < 7; ++k) {
      GaussianModel plus = at, minus = at;
      const double h = 1e-6 * std::max(1.0, std::abs(at.p(k)));
      plus.p(k) += h;
      minus.p(k) -= h;
      residuals(plus, rp);
      residuals(minus, rm);
      j.col(k) = (rp - rm) / (2 * h);
    }
  };
  for (int iteration = 0; iteration < 50; ++iteration) {
    jacobian_at(m);
    const Eigen::Matrix<double, 7, 7> jtj = j.transpose() * j;
    const Eigen::Matrix<double, 7, 1> jtr = j.transpose() * r;
    bool improved = false;
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      Eigen::Matrix<double, 7, 7> damped = jtj;
      damped.diagonal() += lambda * jtj.diagonal().cwiseMax(1e-12);
      const Eigen::Matrix<double, 7, 1> step = damped.ldlt().solve(-jtr);
      GaussianModel next = m;
      next.p += step;
      residuals(next, r_step);
      const double next_cost = r_step.squaredNorm();
      if (std::isfinite(next_cost) && next_cost < cost) {
        const bool converged = cost - next_cost < 1e-12 * cost || step.segment<2>(1).norm() < 1e-9;
        m = next;
        r = r_step;
        cost = next_cost;
        lambda = std::max(lambda / 10, 1e-10);
        improved = true;
        if (converged) iteration = 50;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  FitResult out;
  out.model = m;
  const double s1 = std::exp(m.p(3)), s2 = std::exp(m.p(4));
  const Eigen::Vector2d shift(m.p(1) - start.p(1), m.p(2) - start.p(2));
  out.ok = m.p.allFinite() && m.p(0) > 0 && shift.norm() < 3 && s1 > 0.2 && s2 > 0.2 && s1 < 50 && s2 < 50;
  if (out.ok) {
    jacobian_at(m);  // at the solution, for the covariance
    const Eigen::Matrix<double, 7, 7> info = j.transpose() * j;
    const Eigen::Matrix<double, 7, 7> cov = sigma_noise * sigma_noise * info.completeOrthogonalDecomposition().pseudoInverse();
    out.position_covariance = cov.block<2, 2>(1, 1);
  }
  return out;
}

cv::Mat to_float(const cv::Mat& image) {
  cv::Mat out;
  image.convertTo(out, CV_32F);
  return out;
}

}  // namespace

constexpr std::string_view kSpotRejectionNames[] = {"none", "no spot", "competing peaks", "saturated",
                                                    "at the image border"};

std::string_view to_string(SpotRejection rejection) {
  return name_at(kSpotRejectionNames, rejection);
}

void SpotOptions::check() const {
  const auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("SpotOptions: ") + what);
  };
  require(search_radius_px >= 0, "search_radius_px must not be negative");
  require(template_sigma_px > 0, "template_sigma_px must be above 0");
  require(min_ncc >= -1 && min_ncc <= 1, "min_ncc must be within [-1, 1]");
  require(min_peak_snr >= 0, "min_peak_snr must not be negative");
  require(saturation_level > 0, "saturation_level must be above 0");
  require(competing_peak_ratio > 0 && competing_peak_ratio <= 1, "competing_peak_ratio must be within (0, 1]");
}

namespace {

struct Peak {
  cv::Point at;  // in frame coordinates
  double ncc;
  double height;
};

// Normalised cross-correlation with a Gaussian template over `region`, and the
// matched-filter height at the same places to rank the peaks: the local maxima at
// or above min_ncc, highest first. `ncc` gets the correlation map, `best_ncc` its
// maximum.
std::vector<Peak> correlation_peaks(const cv::Mat& diff, const cv::Rect& region, int half, const SpotOptions& o, cv::Mat& ncc,
                                    double& best_ncc) {
  cv::Mat kernel_1d = cv::getGaussianKernel(2 * half + 1, o.template_sigma_px, CV_32F);
  const cv::Mat spot_template = kernel_1d * kernel_1d.t();
  cv::matchTemplate(diff(region), spot_template, ncc, cv::TM_CCOEFF_NORMED);
  cv::Mat dilated;
  cv::dilate(ncc, dilated, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * half + 1, 2 * half + 1)));
  std::vector<Peak> peaks;
  for (int y = 0; y < ncc.rows; ++y) {
    for (int x = 0; x < ncc.cols; ++x) {
      const float c = ncc.at<float>(y, x);
      best_ncc = std::max(best_ncc, static_cast<double>(c));
      if (c < o.min_ncc || c < dilated.at<float>(y, x)) continue;
      const cv::Point at(region.x + x + half, region.y + y + half);
      peaks.push_back({at, c, diff.at<float>(at)});
    }
  }
  std::sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) { return a.height > b.height; });
  return peaks;
}

// NCC peak interpolation: a parabola through the peak (at `c` in the map, `at` in
// the frame) and its neighbours per axis.
Eigen::Vector2d interpolate_peak(const cv::Mat& ncc, const cv::Point& c, const cv::Point& at) {
  const auto parabola = [](double left, double centre, double right) {
    const double denominator = left - 2 * centre + right;
    return std::abs(denominator) > 1e-12 ? std::clamp(0.5 * (left - right) / denominator, -0.5, 0.5) : 0.0;
  };
  Eigen::Vector2d interpolated(at.x, at.y);
  if (c.x > 0 && c.x + 1 < ncc.cols) interpolated.x() += parabola(ncc.at<float>(c.y, c.x - 1), ncc.at<float>(c), ncc.at<float>(c.y, c.x + 1));
  if (c.y > 0 && c.y + 1 < ncc.rows) interpolated.y() += parabola(ncc.at<float>(c.y - 1, c.x), ncc.at<float>(c), ncc.at<float>(c.y + 1, c.x));
  return interpolated;
}

// The spot as the Gaussian fit describes it: position, covariance, height, axes.
void take_fit(const FitResult& fit, Spot& spot) {
  spot.gaussian_fit = true;
  spot.pixel = fit.model.p.segment<2>(1);
  spot.covariance = fit.position_covariance;
  // The fitted height is that of the pixel-averaged spot; the spot's own peak is
  // higher by the ratio of the two Gaussians' normalisations.
  const Eigen::Matrix2d spot_cov = fit.model.spot_covariance();
  spot.amplitude = fit.model.p(0) * std::sqrt((spot_cov + Eigen::Matrix2d::Identity() / 12.0).determinant() / spot_cov.determinant());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> axes(spot_cov);
  spot.sigma_minor_px = std::sqrt(axes.eigenvalues()(0));
  spot.sigma_major_px = std::sqrt(axes.eigenvalues()(1));
  const Eigen::Vector2d major = axes.eigenvectors().col(1);
  spot.angle_rad = std::atan2(major.y(), major.x());
  if (spot.angle_rad <= -std::numbers::pi / 2) spot.angle_rad += std::numbers::pi;
  if (spot.angle_rad > std::numbers::pi / 2) spot.angle_rad -= std::numbers::pi;
}

}  // namespace

SpotDetection detect_spot(const cv::Mat& frame_in, const cv::Mat& background_in, const SpotOptions& o) {
  o.check();
  SpotDetection out;
  const auto reject = [&](SpotRejection why, std::string text) {
    out.rejection = why;
    out.reason = std::move(text);
    return out;
  };
  if (frame_in.empty() || frame_in.channels() != 1) return reject(SpotRejection::NoSpot, "the frame is empty or not one channel");
  if (!background_in.empty() && background_in.size() != frame_in.size()) {
    return reject(SpotRejection::NoSpot, "the background frame has another size than the spot frame");
  }
  const cv::Mat frame = to_float(frame_in);
  const cv::Rect image(0, 0, frame.cols, frame.rows);
  cv::Rect region = image;
  if (o.predicted_px && o.search_radius_px > 0) {
    const int r = static_cast<int>(std::ceil(o.search_radius_px));
    region = cv::Rect(static_cast<int>(std::floor(o.predicted_px->x())) - r, static_cast<int>(std::floor(o.predicted_px->y())) - r,
                      2 * r + 1, 2 * r + 1) & image;
  }
  const int half = static_cast<int>(std::ceil(3 * o.template_sigma_px));
  if (region.width < 2 * half + 3 || region.height < 2 * half + 3) {
    return reject(SpotRejection::AtBorder, "the search region " + format_px(o.predicted_px.value_or(Eigen::Vector2d::Zero())) +
                                              " lies (nearly) outside the frame");
  }
  cv::Mat diff;
  if (!background_in.empty()) {
    // The background frame was taken a few seconds earlier; a part still cooling
    // from the last lamp run (or warming) shifts the region by more than a spot's
    // height, and tilts it: the plane is matched in the search region.
    diff = frame - to_float(background_in);
  } else {
    diff = frame.clone();
  }
  subtract_plane(diff, region);
  const cv::Mat diff_region = diff(region);
  const double sigma_noise = std::max(robust_sigma(diff_region), 1e-6);

  cv::Mat ncc;
  double best_ncc = -1;
  std::vector<Peak> peaks = correlation_peaks(diff, region, half, o, ncc, best_ncc);
  if (peaks.empty()) {
    std::ostringstream why;
    why.precision(2);
    why << "no peak with template correlation >= " << o.min_ncc << " (best " << best_ncc << ")";
    return reject(SpotRejection::NoSpot, why.str());
  }
  const Peak& best = peaks.front();
  for (std::size_t i = 1; i < peaks.size(); ++i) {
    const double distance = std::hypot(peaks[i].at.x - best.at.x, peaks[i].at.y - best.at.y);
    if (distance > 2 * half && peaks[i].height >= o.competing_peak_ratio * best.height) {
      std::ostringstream why;
      why << "two spots at " << format_px({best.at.x, best.at.y}) << " and " << format_px({peaks[i].at.x, peaks[i].at.y})
          << ", the second " << static_cast<int>(std::round(100 * peaks[i].height / best.height))
          << " % as high: a reflection?";
      return reject(SpotRejection::CompetingPeaks, why.str());
    }
  }
  const double rough_snr = best.height / sigma_noise;
  if (rough_snr < o.min_peak_snr) {
    std::ostringstream why;
    why.precision(2);
    why << "peak SNR " << rough_snr << " below " << o.min_peak_snr << " at " << format_px({best.at.x, best.at.y});
    return reject(SpotRejection::NoSpot, why.str());
  }
  const int fit_half = std::max(4, half + 1);
  const cv::Rect window(best.at.x - fit_half, best.at.y - fit_half, 2 * fit_half + 1, 2 * fit_half + 1);
  if ((window & image) != window) {
    return reject(SpotRejection::AtBorder, "the spot at " + format_px({best.at.x, best.at.y}) + " is within " +
                                               std::to_string(fit_half) + " px of the frame border");
  }
  double raw_max = 0;
  cv::minMaxLoc(frame(window), nullptr, &raw_max);
  if (raw_max >= o.saturation_level) {
    return reject(SpotRejection::Saturated, "the spot at " + format_px({best.at.x, best.at.y}) +
                                                " reaches the saturation level " + std::to_string(static_cast<int>(o.saturation_level)));
  }

  const Eigen::Vector2d interpolated =
      interpolate_peak(ncc, cv::Point(best.at.x - region.x - half, best.at.y - region.y - half), best.at);

  GaussianModel start;
  start.p << best.height, interpolated.x(), interpolated.y(), std::log(o.template_sigma_px), std::log(o.template_sigma_px), 0.0, 0.0;
  const FitResult fit = fit_gaussian(diff, window, start, sigma_noise);
  Spot& spot = out.spot;
  spot.ncc = best.ncc;
  if (fit.ok) {
    take_fit(fit, spot);
  } else {
    spot.pixel = interpolated;
    spot.amplitude = best.height;
    spot.sigma_major_px = spot.sigma_minor_px = o.template_sigma_px;
    // Without a fit, the position is known to about the template width over the SNR.
    const double s = o.template_sigma_px / rough_snr;
    spot.covariance = Eigen::Matrix2d::Identity() * (s * s + 1.0 / 12);
  }
  spot.peak_snr = spot.amplitude / sigma_noise;
  out.found = true;
  return out;
}

std::vector<AssignedSpot> detect_spots(const cv::Mat& frame, const cv::Mat& background,
                                       const std::vector<ExpectedSpot>& expected, const SpotOptions& options,
                                       double max_distance_px) {
  std::vector<AssignedSpot> out;
  for (const ExpectedSpot& e : expected) {
    double nearest = INFINITY;
    for (const ExpectedSpot& other : expected) {
      if (other.id != e.id) nearest = std::min(nearest, (other.predicted_px - e.predicted_px).norm());
    }
    SpotOptions o = options;
    o.predicted_px = e.predicted_px;
    o.search_radius_px = std::min(max_distance_px, 0.5 * nearest);
    AssignedSpot a{e.id, detect_spot(frame, background, o)};
    if (a.detection.found && (a.detection.spot.pixel - e.predicted_px).norm() > o.search_radius_px) {
      a.detection = SpotDetection{false, SpotRejection::NoSpot,
                                  "the nearest spot lies " + std::to_string(static_cast<int>((a.detection.spot.pixel - e.predicted_px).norm())) +
                                      " px from the prediction, beyond the " + std::to_string(static_cast<int>(o.search_radius_px)) + " px allowed",
                                  {}};
    }
    out.push_back(a);
  }
  return out;
}

}  // namespace thermocell
