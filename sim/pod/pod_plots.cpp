#include "sim/pod/pod_plots.hpp"

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace thermocell::sim {
namespace {

const cv::Scalar kInk(40, 40, 40), kGrid(225, 225, 225), kCurve(160, 80, 0), kBound(40, 40, 200), kHit(60, 150, 60),
    kMiss(60, 60, 200), kLimit(0, 140, 220);
constexpr int kWidth = 800, kHeight = 560;
constexpr int kLeft = 80, kRight = 30, kTop = 50, kBottom = 70;

// A plot area with a logarithmic x axis of sizes and a linear or logarithmic y axis.
struct Axes {
  double x_from, x_to;  // mm
  double y_from, y_to;
  bool log_y = false;
  cv::Point at(double x, double y) const {
    const double fx = (std::log(x) - std::log(x_from)) / (std::log(x_to) - std::log(x_from));
    const double fy =
        log_y ? (std::log(y) - std::log(y_from)) / (std::log(y_to) - std::log(y_from)) : (y - y_from) / (y_to - y_from);
    return {
        kLeft + static_cast<int>(std::lround(fx * (kWidth - kLeft - kRight))),
        kHeight - kBottom - static_cast<int>(std::lround(std::clamp(fy, -0.02, 1.02) * (kHeight - kTop - kBottom)))};
  }
};

void text(cv::Mat& image, const std::string& s, cv::Point at, double scale = 0.5, const cv::Scalar& colour = kInk) {
  cv::putText(image, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

// 1-2-5 ticks over a log axis.
std::vector<double> log_ticks(double from, double to) {
  std::vector<double> ticks;
  for (double decade = std::pow(10, std::floor(std::log10(from))); decade <= to; decade *= 10) {
    for (const double m : {1.0, 2.0, 5.0}) {
      if (m * decade >= from * 0.999 && m * decade <= to * 1.001) ticks.push_back(m * decade);
    }
  }
  return ticks;
}

std::string tick_label(double v) {
  return v >= 10 || v == std::round(v) ? fmt::format("{:g}", v) : fmt::format("{:.1f}", v);
}

cv::Mat frame(const Axes& axes, const std::string& title, const std::string& y_label,
              const std::vector<double>& y_ticks) {
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(255, 255, 255));
  for (const double x : log_ticks(axes.x_from, axes.x_to)) {
    cv::line(image, axes.at(x, axes.y_from), axes.at(x, axes.y_to), kGrid);
    text(image, tick_label(x), axes.at(x, axes.y_from) + cv::Point(-8, 20), 0.45);
  }
  for (const double y : y_ticks) {
    cv::line(image, axes.at(axes.x_from, y), axes.at(axes.x_to, y), kGrid);
    text(image, tick_label(y), axes.at(axes.x_from, y) + cv::Point(-45, 5), 0.45);
  }
  cv::rectangle(image, axes.at(axes.x_from, axes.y_to), axes.at(axes.x_to, axes.y_from), kInk);
  text(image, title, {kLeft, 30}, 0.6);
  text(image, "insert diameter a (mm)", {kWidth / 2 - 90, kHeight - 25});
  text(image, y_label, {10, kTop - 10}, 0.45);
  return image;
}

void dashed(cv::Mat& image, cv::Point a, cv::Point b, const cv::Scalar& colour) {
  const double length = std::hypot(b.x - a.x, b.y - a.y);
  for (double s = 0; s < length; s += 12) {
    const double e = std::min(length, s + 7);
    cv::line(image, a + (b - a) * (s / length), a + (b - a) * (e / length), colour, 2, cv::LINE_AA);
  }
}

Axes size_axes(const pod::PodFit& fit, const std::vector<pod::Observation>& data) {
  double from = fit.smallest_mm > 0 ? fit.smallest_mm : 1, to = std::max(fit.largest_mm, from * 2);
  for (const pod::Observation& o : data) {
    from = std::min(from, o.size_mm);
    to = std::max(to, o.size_mm);
  }
  return {from * 0.8, to * 1.25, 0, 1};
}

}  // namespace

cv::Mat plot_pod_curve(const pod::PodFit& fit, const std::vector<pod::Observation>& data, const std::string& title) {
  const Axes axes = size_axes(fit, data);
  cv::Mat image = frame(axes, title, "POD", {0, 0.2, 0.4, 0.5, 0.6, 0.8, 0.9, 1.0});
  // The data at 0 and 1, spread a little in y by their order so that they do not hide each other.
  for (std::size_t i = 0; i < data.size(); ++i) {
    const double jitter = 0.015 * static_cast<double>(i % 5);
    const double y = data[i].hit ? 1 - jitter : jitter;
    cv::circle(image, axes.at(data[i].size_mm, y), 3, data[i].hit ? kHit : kMiss, 1, cv::LINE_AA);
  }
  if (!fit.fitted) {
    text(image, "no POD curve: " + (fit.problem.empty() ? std::string("every flaw found") : fit.problem),
         {kLeft + 10, kHeight / 2}, 0.5, kBound);
    if (fit.a90_95) {
      text(image,
           fmt::format("a90/95 <= {:.2f} mm ({} of {} hits, binomial)", *fit.a90_95, pod::kBinomialDemonstrationHits,
                       pod::kBinomialDemonstrationHits),
           {kLeft + 10, kHeight / 2 + 24}, 0.5, kBound);
      dashed(image, axes.at(*fit.a90_95, 0), axes.at(*fit.a90_95, 0.9), kBound);
    }
    return image;
  }
  std::vector<cv::Point> curve, bound;
  for (int k = 0; k <= 200; ++k) {
    const double a = axes.x_from * std::pow(axes.x_to / axes.x_from, k / 200.0);
    curve.push_back(axes.at(a, *fit.pod(a)));
    bound.push_back(axes.at(a, *fit.pod_lower_95(a)));
  }
  cv::polylines(image, curve, false, kCurve, 2, cv::LINE_AA);
  for (std::size_t k = 0; k + 1 < bound.size(); k += 2) cv::line(image, bound[k], bound[k + 1], kBound, 2, cv::LINE_AA);
  // Lower right: the misses lie left, the curve there is at 1.
  int row = kHeight - kBottom - 120;
  const auto legend = [&](const std::string& s, const cv::Scalar& colour) {
    text(image, s, {kWidth - kRight - 300, row}, 0.5, colour);
    row += 22;
  };
  legend(fmt::format("{} (n = {}, {} hits)", fit.model == "ahat_vs_a" ? "a-hat vs a" : "hit/miss", fit.n, fit.hits),
         kInk);
  if (fit.a50) legend(fmt::format("a50 = {:.2f} mm", *fit.a50), kCurve);
  if (fit.a90) {
    legend(fmt::format("a90 = {:.2f} mm", *fit.a90), kCurve);
    if (*fit.a90 < axes.x_to) dashed(image, axes.at(*fit.a90, 0), axes.at(*fit.a90, 0.9), kCurve);
  }
  if (fit.a90_95) {
    legend(fmt::format("a90/95 = {:.2f} mm", *fit.a90_95), kBound);
    dashed(image, axes.at(*fit.a90_95, 0), axes.at(*fit.a90_95, 0.9), kBound);
  } else {
    legend("a90/95: " + fit.problem.substr(0, 40), kBound);
  }
  dashed(image, axes.at(axes.x_from, 0.9), axes.at(axes.x_to, 0.9), kGrid * 0.8);
  return image;
}

cv::Mat plot_ahat_vs_a(const pod::PodFit& fit, const std::vector<pod::Observation>& data, const pod::AhatLimits& limits,
                       const std::string& title) {
  Axes axes = size_axes(fit, data);
  axes.log_y = true;
  axes.y_from = std::max(0.1, limits.noise_floor / 3);
  axes.y_to = limits.decision * 10;
  for (const pod::Observation& o : data) axes.y_to = std::max(axes.y_to, o.a_hat * 1.3);
  if (limits.saturation > 0) axes.y_to = std::min(axes.y_to, limits.saturation * 1.5);
  cv::Mat image = frame(axes, title, "a-hat (sigma)", log_ticks(axes.y_from, axes.y_to));
  for (const pod::Observation& o : data) {
    const double y = std::clamp(o.a_hat, axes.y_from, axes.y_to);
    cv::circle(image, axes.at(o.size_mm, y), 3, o.hit ? kHit : kMiss, 1, cv::LINE_AA);
  }
  cv::line(image, axes.at(axes.x_from, limits.decision), axes.at(axes.x_to, limits.decision), kBound, 2, cv::LINE_AA);
  text(image, fmt::format("decision {:g}", limits.decision), axes.at(axes.x_from, limits.decision) + cv::Point(5, -6),
       0.45, kBound);
  if (limits.noise_floor > 0) {
    dashed(image, axes.at(axes.x_from, limits.noise_floor), axes.at(axes.x_to, limits.noise_floor), kLimit);
    text(image, "noise floor (left-censored)", axes.at(axes.x_from, limits.noise_floor) + cv::Point(5, -6), 0.45,
         kLimit);
  }
  if (limits.saturation > 0 && limits.saturation < axes.y_to) {
    dashed(image, axes.at(axes.x_from, limits.saturation), axes.at(axes.x_to, limits.saturation), kLimit);
    text(image, "saturation (right-censored)", axes.at(axes.x_from, limits.saturation) + cv::Point(5, 14), 0.45,
         kLimit);
  }
  if (fit.fitted && fit.parameters.size() == 3) {
    const double b0 = fit.parameters[0], b1 = fit.parameters[1];
    cv::line(image, axes.at(axes.x_from, std::exp(b0 + b1 * std::log(axes.x_from))),
             axes.at(axes.x_to, std::exp(b0 + b1 * std::log(axes.x_to))), kCurve, 2, cv::LINE_AA);
    text(image,
         fmt::format("ln a-hat = {:.2f} + {:.2f} ln a, tau {:.2f}; n = {}, {} / {} censored", b0, b1, fit.parameters[2],
                     fit.n, fit.left_censored, fit.right_censored),
         {kLeft + 10, kTop + 25}, 0.45, kCurve);
  } else {
    text(image, "no fit: " + fit.problem, {kLeft + 10, kTop + 25}, 0.45, kBound);
  }
  return image;
}

}  // namespace thermocell::sim
