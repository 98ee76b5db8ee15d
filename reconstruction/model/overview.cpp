#include "reconstruction/model/overview.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <numeric>
#include <string>

namespace thermocell {
namespace {
constexpr int kMargin = 24;
}

Overview::Overview(const Mesh& mesh, int width_px) : mesh_(mesh), width_px_(width_px) {
  height_px_ = 2 * kMargin;
  if (mesh.vertices.empty()) return;
  // Principal axes of the vertices: the largest across, the second up, the
  // smallest the direction of view.
  for (const auto& v : mesh.vertices) mean_ += v.cast<double>();
  mean_ /= static_cast<double>(mesh.vertices.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d d = v.cast<double>() - mean_;
    covariance += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);  // eigenvalues ascending
  across_ = solver.eigenvectors().col(2);
  view_ = solver.eigenvectors().col(0);
  // Looking at the side the normals face: the view runs against them.
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  for (const auto& n : mesh.normals) mean_normal += n.cast<double>();
  if (mean_normal.dot(view_) > 0) view_ = -view_;
  up_ = across_.cross(view_).normalized();  // right-handed: across x up points at the viewer, -view
  std::vector<Eigen::Vector3d> projected(mesh.vertices.size());
  lo_ = Eigen::Vector2d(INFINITY, INFINITY);
  hi_ = Eigen::Vector2d(-INFINITY, -INFINITY);
  for (std::size_t i = 0; i < projected.size(); ++i) {
    const Eigen::Vector3d d = mesh.vertices[i].cast<double>() - mean_;
    projected[i] = {d.dot(across_), d.dot(up_), d.dot(view_)};
    lo_ = lo_.cwiseMin(projected[i].head<2>());
    hi_ = hi_.cwiseMax(projected[i].head<2>());
  }
  const double extent_x = std::max(hi_.x() - lo_.x(), 1e-6), extent_y = std::max(hi_.y() - lo_.y(), 1e-6);
  scale_ = std::min((width_px - 2 * kMargin) / extent_x, (width_px - 2 * kMargin) / extent_y);
  height_px_ = static_cast<int>(std::ceil(extent_y * scale_)) + 2 * kMargin + 28;
  corners_.resize(projected.size());
  for (std::size_t i = 0; i < projected.size(); ++i) corners_[i] = pixel(projected[i]);
  // Painter's order: far triangles first, so the near side of a curved part covers them.
  order_.resize(mesh.triangles.size());
  std::iota(order_.begin(), order_.end(), 0);
  std::vector<double> depth(mesh.triangles.size());
  for (std::size_t t = 0; t < depth.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    depth[t] = projected[tri[0]].z() + projected[tri[1]].z() + projected[tri[2]].z();
  }
  std::sort(order_.begin(), order_.end(), [&](std::size_t a, std::size_t b) { return depth[a] > depth[b]; });
}

cv::Point Overview::pixel(const Eigen::Vector3d& p) const {
  return cv::Point(static_cast<int>(std::lround(kMargin + (p.x() - lo_.x()) * scale_)),
                   static_cast<int>(std::lround(kMargin + (hi_.y() - p.y()) * scale_)));
}

cv::Mat Overview::render(const std::vector<Rgb>& colors, const std::vector<Defect>& defects) const {
  CV_Assert(colors.size() == mesh_.vertices.size());
  cv::Mat image(height_px_, width_px_, CV_8UC3, cv::Scalar(255, 255, 255));
  if (mesh_.vertices.empty()) return image;
  for (const std::size_t t : order_) {
    const auto& tri = mesh_.triangles[t];
    const cv::Point corners[3] = {corners_[tri[0]], corners_[tri[1]], corners_[tri[2]]};
    int rgb[3] = {0, 0, 0};
    for (const auto v : tri) {
      for (int k = 0; k < 3; ++k) rgb[k] += colors[v][static_cast<std::size_t>(k)];
    }
    cv::fillConvexPoly(image, corners, 3, cv::Scalar(rgb[2] / 3.0, rgb[1] / 3.0, rgb[0] / 3.0), cv::LINE_8);
  }
  for (const Defect& d : defects) {
    const Eigen::Vector3d rel = d.centroid_in_part - mean_;
    const cv::Point c = pixel({rel.dot(across_), rel.dot(up_), 0});
    const int radius = static_cast<int>(std::lround(d.equivalent_diameter_mm / 2 * scale_)) + 6;
    cv::circle(image, c, radius, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
    cv::putText(image, "D" + std::to_string(d.id), c + cv::Point(radius + 2, -radius), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  const int bar = static_cast<int>(std::lround(100 * scale_));
  const cv::Point start(kMargin, height_px_ - 16);
  cv::line(image, start, start + cv::Point(bar, 0), cv::Scalar(0, 0, 0), 2);
  cv::putText(image, "100 mm", start + cv::Point(bar + 6, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return image;
}

}  // namespace thermocell
