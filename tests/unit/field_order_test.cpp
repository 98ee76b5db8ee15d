// Field order: Spread never puts neighbours one after the other while another
// field is left, and travels less than a random order.
#include <catch2/catch.hpp>

#include <algorithm>
#include <random>

#include "sequencer/field_order.hpp"
#include "tests/support/plate_scene.hpp"

using namespace thermocell;

namespace {

// A 6 x 5 grid of fields 150 mm apart, like the demo panel's.
config::PlanConfig grid_plan(config::FieldOrder order) {
  std::vector<Eigen::Vector3d> centres;
  for (int j = 0; j < 5; ++j) {
    for (int i = 0; i < 6; ++i) centres.emplace_back(150.0 * i, 150.0 * j, 0);
  }
  config::PlanConfig plan = test::plate_plan(centres, {Eigen::Vector3d::Zero()}, {0.4, 1, 1, 8});
  plan.field_order = order;
  return plan;
}

std::vector<int> all_ids(const config::PlanConfig& plan) {
  std::vector<int> ids;
  for (const auto& f : plan.fields) ids.push_back(f.id);
  return ids;
}

double distance(const config::PlanConfig& plan, int a, int b) {
  return (plan.fields[static_cast<std::size_t>(a - 1)].base_from_cam.translation() -
          plan.fields[static_cast<std::size_t>(b - 1)].base_from_cam.translation())
      .norm();
}

}  // namespace

TEST_CASE("As planned keeps the plan's order") {
  const auto plan = grid_plan(config::FieldOrder::AsPlanned);
  CHECK(sequencer::measurement_order(plan, all_ids(plan)) == all_ids(plan));
}

TEST_CASE("Spread measures every field once and never a neighbour right after its neighbour") {
  const auto plan = grid_plan(config::FieldOrder::Spread);
  const auto ids = all_ids(plan);
  const auto order = sequencer::measurement_order(plan, ids);
  REQUIRE(order.size() == ids.size());
  CHECK(order.front() == ids.front());
  auto sorted = order;
  std::sort(sorted.begin(), sorted.end());
  CHECK(sorted == ids);
  int neighbours_in_a_row = 0;
  for (std::size_t i = 1; i < order.size(); ++i) {
    // Grid neighbours are 150 mm apart (212 mm diagonally): both count as neighbours.
    if (distance(plan, order[i], order[i - 1]) < 1.5 * 150) ++neighbours_in_a_row;
  }
  // Only at the very end may every field left be a neighbour of the last.
  CHECK(neighbours_in_a_row <= 1);

  // It keeps the travel bounded: well below a random order's.
  std::mt19937 random(7);
  double random_travel = 0;
  for (int k = 0; k < 20; ++k) {
    auto shuffled = ids;
    std::shuffle(shuffled.begin(), shuffled.end(), random);
    random_travel += sequencer::travel_mm(plan, shuffled) / 20;
  }
  CHECK(sequencer::travel_mm(plan, order) < 0.8 * random_travel);
}

TEST_CASE("Spread on resume orders only the fields left") {
  const auto plan = grid_plan(config::FieldOrder::Spread);
  const std::vector<int> left = {4, 9, 10, 22, 30};
  const auto order = sequencer::measurement_order(plan, left);
  auto sorted = order;
  std::sort(sorted.begin(), sorted.end());
  CHECK(sorted == left);
  CHECK(order.front() == 4);
  // 9 and 10 are neighbours: they are not measured one after the other while 22 or 30 is left.
  const auto at = [&](int id) { return std::find(order.begin(), order.end(), id) - order.begin(); };
  CHECK(std::abs(at(9) - at(10)) > 1);
}
