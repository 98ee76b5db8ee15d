#include "reconstruction/overview.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <numeric>
#include <string>

namespace thermocell {

cv::Mat render_overview(const Mesh& mesh, const std::vector<Rgb>& colors, const std::vector<Defect>& defects, int width_px) {
  CV_Assert(colors.size() == mesh.vertices.size());
  const int margin = 24;
  if (mesh.vertices.empty()) return cv::Mat(margin * 2, width_px, CV_8UC3, cv::Scalar(255, 255, 255));
  // Principal axes of the vertices: the largest across, the second up, the
  // smallest the direction of view.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& v : mesh.vertices) mean += v.cast<double>();
  mean /= static_cast<double>(mesh.vertices.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d d = v.cast<double>() - mean;
    covariance += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);  // eigenvalues ascending
  Eigen::Vector3d across = solver.eigenvectors().col(2), up = solver.eigenvectors().col(1), view = solver.eigenvectors().col(0);
  // Looking at the side the normals face: the view runs against them.
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  for (const auto& n : mesh.normals) mean_normal += n.cast<double>();
  if (mean_normal.dot(view) > 0) view = -view;
  up = across.cross(view).normalized();  // right-handed: across x up points at the viewer, -view
  std::vector<Eigen::Vector3d> projected(mesh.vertices.size());
  Eigen::Vector2d lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
  for (std::size_t i = 0; i < projected.size(); ++i) {
    const Eigen::Vector3d d = mesh.vertices[i].cast<double>() - mean;
    projected[i] = {d.dot(across), d.dot(up), d.dot(view)};
    lo = lo.cwiseMin(projected[i].head<2>());
    hi = hi.cwiseMax(projected[i].head<2>());
  }
  const double extent_x = std::max(hi.x() - lo.x(), 1e-6), extent_y = std::max(hi.y() - lo.y(), 1e-6);
  const double scale = std::min((width_px - 2 * margin) / extent_x, (width_px - 2 * margin) / extent_y);  // px per mm
  const int height_px = static_cast<int>(std::ceil(extent_y * scale)) + 2 * margin + 28;
  cv::Mat image(height_px, width_px, CV_8UC3, cv::Scalar(255, 255, 255));
  const auto pixel = [&](const Eigen::Vector3d& p) {
    return cv::Point(static_cast<int>(std::lround(margin + (p.x() - lo.x()) * scale)),
                     static_cast<int>(std::lround(margin + (hi.y() - p.y()) * scale)));
  };
  // Painter's order: far triangles first, so the near side of a curved part covers them.
  std::vector<std::size_t> order(mesh.triangles.size());
  std::iota(order.begin(), order.end(), 0);
  const auto depth = [&](std::size_t t) {
    const auto& tri = mesh.triangles[t];
    return projected[tri[0]].z() + projected[tri[1]].z() + projected[tri[2]].z();
  };
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return depth(a) > depth(b); });
  for (const std::size_t t : order) {
    const auto& tri = mesh.triangles[t];
    const cv::Point corners[3] = {pixel(projected[tri[0]]), pixel(projected[tri[1]]), pixel(projected[tri[2]])};
    int rgb[3] = {0, 0, 0};
    for (const auto v : tri) {
      for (int k = 0; k < 3; ++k) rgb[k] += colors[v][static_cast<std::size_t>(k)];
    }
    const cv::Scalar bgr(rgb[2] / 3.0, rgb[1] / 3.0, rgb[0] / 3.0);
    cv::fillConvexPoly(image, corners, 3, bgr, cv::LINE_8);
  }
  for (const Defect& d : defects) {
    const Eigen::Vector3d rel = d.centroid_in_part - mean;
    const cv::Point c = pixel({rel.dot(across), rel.dot(up), 0});
    const int radius = static_cast<int>(std::lround(d.equivalent_diameter_mm / 2 * scale)) + 6;
    cv::circle(image, c, radius, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
    cv::putText(image, "D" + std::to_string(d.id), c + cv::Point(radius + 2, -radius), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  const int bar = static_cast<int>(std::lround(100 * scale));
  const cv::Point start(margin, height_px - 16);
  cv::line(image, start, start + cv::Point(bar, 0), cv::Scalar(0, 0, 0), 2);
  cv::putText(image, "100 mm", start + cv::Point(bar + 6, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return image;
}

}  // namespace thermocell
