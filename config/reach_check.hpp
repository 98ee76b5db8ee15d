#pragma once

#include <string>
#include <utility>
#include <vector>

#include "config/cell.hpp"
#include "reconstruction/mesh/mesh.hpp"

// Whether the cell's projectors can draw every plan's reference points: each point goes to the projector its plan names for it, or
// to the cell's only projector, and that projector must reach it
// (reconstruction/plan/projector_reach.hpp) on the part's nominal mesh. The daemon checks
// this before it starts, and --check-config prints what it found.
namespace thermocell::config {

// The problems of one plan, each naming its field and point:
// "field 3: reference_points_mm[2] (120.5, -40, -3.1): projector 'left' does not reach it: occluded by the part".
// `drawn`, when given (one count per projector), gets the points each projector reaches.
std::vector<std::string> reach_problems(const PlanConfig& plan, const std::vector<ProjectorConfig>& projectors,
                                        const Mesh& mesh, std::vector<std::size_t>* drawn = nullptr);

// Every plan of the cell, each on its part's mesh. Throws ConfigError naming the
// plan file and its first problem (and how many more there are); returns how many
// points each projector draws over all plans, in the cell's order.
std::vector<std::pair<std::string, std::size_t>> check_projector_reach(const CellConfig& cell);

// The sites of the cell's projectors, in their order.
std::vector<ProjectorSite> projector_sites(const std::vector<ProjectorConfig>& projectors);

}  // namespace thermocell::config
