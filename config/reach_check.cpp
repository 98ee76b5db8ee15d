#include "config/reach_check.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "config/part_mesh.hpp"
#include "core/error.hpp"

namespace thermocell::config {

std::vector<ProjectorSite> projector_sites(const std::vector<ProjectorConfig>& projectors) {
  std::vector<ProjectorSite> sites;
  for (const ProjectorConfig& p : projectors) sites.push_back(p.site());
  return sites;
}

std::vector<std::string> reach_problems(const PlanConfig& plan, const std::vector<ProjectorConfig>& projectors,
                                        const Mesh& mesh, std::vector<std::size_t>* drawn) {
  std::vector<std::string> problems;
  std::string names;
  for (const ProjectorConfig& p : projectors) names += (names.empty() ? "'" : ", '") + p.name + "'";
  const ReachModel model(mesh);
  for (const FieldPlan& field : plan.fields) {
    const std::string at = fmt::format("field {}", field.id);
    if (field.reference_projectors.empty() && projectors.size() > 1 && !field.reference_points_in_part.empty()) {
      problems.push_back(at + fmt::format(": the cell has {} projectors ({}): reference_projectors must name one per "
                                          "point (thermocell-plan --cell assigns them)",
                                          projectors.size(), names));
      continue;
    }
    for (std::size_t j = 0; j < field.reference_points_in_part.size(); ++j) {
      const Eigen::Vector3d& point = field.reference_points_in_part[j];
      const std::string point_at = at + fmt::format(": reference_points_mm[{}] ({:.3f}, {:.3f}, {:.3f})", j, point.x(),
                                                    point.y(), point.z());
      const ProjectorConfig* projector = &projectors.front();
      if (!field.reference_projectors.empty()) {
        const std::string& name = field.reference_projectors[j];
        const auto it = std::find_if(projectors.begin(), projectors.end(), [&](const auto& p) { return p.name == name; });
        if (it == projectors.end()) {
          problems.push_back(point_at + ": names projector '" + name + "', which the cell does not have (it has " + names + ")");
          continue;
        }
        projector = &*it;
      }
      const ProjectorSite site = projector->site();
      const Reach reach = model.reach(site, point);
      if (!reach.reaches()) {
        problems.push_back(point_at + ": projector '" + projector->name + "' does not reach it: " + reach.describe(site));
      } else if (drawn != nullptr) {
        ++(*drawn)[static_cast<std::size_t>(projector - projectors.data())];
      }
    }
  }
  return problems;
}

std::vector<std::pair<std::string, std::size_t>> check_projector_reach(const CellConfig& cell) {
  std::vector<std::size_t> drawn(cell.projectors.size(), 0);
  for (const PlanEntry& entry : cell.plans) {
    const std::vector<std::string> problems =
        reach_problems(entry.plan, cell.projectors, build_part_mesh(entry.plan.part), &drawn);
    if (problems.empty()) continue;
    std::string problem = problems.front();
    if (problems.size() > 1) problem += fmt::format(" (and {} more)", problems.size() - 1);
    throw ConfigError(entry.plan.file, 0, 0, "reference_points_mm", problem);
  }
  std::vector<std::pair<std::string, std::size_t>> out;
  for (std::size_t i = 0; i < cell.projectors.size(); ++i) out.emplace_back(cell.projectors[i].name, drawn[i]);
  return out;
}

}  // namespace thermocell::config
