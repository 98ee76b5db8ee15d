#include "sequencer/field_order.hpp"

#include <algorithm>
#include <limits>
#include <map>

namespace thermocell::sequencer {
namespace {

std::map<int, Eigen::Vector3d> camera_positions(const config::PlanConfig& plan) {
  std::map<int, Eigen::Vector3d> out;
  for (const auto& f : plan.fields) out[f.id] = f.base_from_cam.translation();
  return out;
}

double neighbour_distance(const std::map<int, Eigen::Vector3d>& positions) {
  std::vector<double> nearest;
  for (const auto& [id, p] : positions) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& [other, q] : positions) {
      if (other != id) best = std::min(best, (p - q).norm());
    }
    if (std::isfinite(best)) nearest.push_back(best);
  }
  if (nearest.empty()) return 0;
  std::nth_element(nearest.begin(), nearest.begin() + static_cast<std::ptrdiff_t>(nearest.size() / 2), nearest.end());
  return nearest[nearest.size() / 2];
}

}  // namespace

std::vector<int> measurement_order(const config::PlanConfig& plan, const std::vector<int>& ids) {
  if (plan.field_order == config::FieldOrder::AsPlanned || ids.size() < 3) return ids;
  const auto positions = camera_positions(plan);
  const double neighbour = kNeighbourFactor * neighbour_distance(positions);
  std::vector<int> left(ids.begin() + 1, ids.end());
  std::vector<int> order{ids.front()};
  while (!left.empty()) {
    const Eigen::Vector3d& last = positions.at(order.back());
    // The nearest field that is no neighbour; if every field left is one, the farthest.
    auto pick = left.end();
    double pick_distance = std::numeric_limits<double>::infinity();
    auto farthest = left.begin();
    double farthest_distance = -1;
    for (auto it = left.begin(); it != left.end(); ++it) {
      const double d = (positions.at(*it) - last).norm();
      if (d >= neighbour && d < pick_distance) {
        pick = it;
        pick_distance = d;
      }
      if (d > farthest_distance) {
        farthest = it;
        farthest_distance = d;
      }
    }
    if (pick == left.end()) pick = farthest;
    order.push_back(*pick);
    left.erase(pick);
  }
  return order;
}

double travel_mm(const config::PlanConfig& plan, const std::vector<int>& order) {
  const auto positions = camera_positions(plan);
  double sum = 0;
  for (std::size_t i = 1; i < order.size(); ++i) sum += (positions.at(order[i]) - positions.at(order[i - 1])).norm();
  return sum;
}

}  // namespace thermocell::sequencer
