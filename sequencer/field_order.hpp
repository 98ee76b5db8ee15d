#pragma once

#include <vector>

#include "config/plan.hpp"

// The order fields are measured in. Heat spreading
// sideways from a field just measured raises the background of its neighbours for
// minutes, so `Spread` never takes a direct neighbour of the last field when
// another field is left, and among the fields far enough away takes the nearest
// one, which bounds the robot's travel. The seed thesis shuffled its fields by hand
// for the same reason.
namespace thermocell::sequencer {

// Fields closer than this many times the plan's typical neighbour spacing (the
// median of each field's nearest-neighbour distance) count as neighbours.
inline constexpr double kNeighbourFactor = 1.5;

// `ids`: the fields to measure (a subset of the plan's, on resume); the first one
// measured is the first of `ids` in the plan. Returns them in measurement order.
std::vector<int> measurement_order(const config::PlanConfig& plan, const std::vector<int>& ids);

// Sum of the camera distances between consecutive fields of `order` (mm).
double travel_mm(const config::PlanConfig& plan, const std::vector<int>& order);

}  // namespace thermocell::sequencer
