// thermocell-plan: covers a part's mesh with camera fields at a stand-off and
// places each field's laser reference points (reconstruction/plan/plan_generator.hpp), then
// writes a plan YAML the daemon runs. The lock-in, robot and material settings come
// from a template plan, or are the seed thesis' defaults. Prints a JSON summary.
// With --cell, each reference point goes to a projector of that cell that reaches it.
// Exit codes: 0 written, 2 bad input, 3 no plan for this part or cell (why on stderr).
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <optional>
#include <tuple>

#include "config/load.hpp"
#include "config/part_mesh.hpp"
#include "config/reach_check.hpp"
#include "reconstruction/mesh/cad_import.hpp"
#include "reconstruction/camera/pnp.hpp"
#include "reconstruction/plan/plan_generator.hpp"
#include "reconstruction/plan/projector_reach.hpp"
#include "tools/grid_option.hpp"

namespace {

using nlohmann::json;
namespace fs = std::filesystem;
constexpr int kBadInput = 2;
constexpr int kNoPlan = 3;

json summary_of(const thermocell::GeneratedPlan& generated, const fs::path& out, double seconds) {
  double min_spread = 1e300, sum_spread = 0, min_ratio = 1e300;
  int planar = 0, dlt_ready = 0;
  for (const auto& f : generated.fields) {
    min_spread = std::min(min_spread, f.points_depth_spread_mm);
    sum_spread += f.points_depth_spread_mm;
    min_ratio = std::min(min_ratio, f.points_singular_value_ratio);
    if (f.points_singular_value_ratio < thermocell::kPlanarRatio) ++planar;
    if (f.points_singular_value_ratio >= thermocell::kDltMinRatio) ++dlt_ready;
  }
  const double n = static_cast<double>(generated.fields.size());
  return {{"plan", out.string()},
          {"fields", generated.fields.size()},
          {"grid", {{"columns", generated.columns}, {"rows", generated.rows}}},
          {"surface", generated.cylinder ? "cylinder" : "plane"},
          {"footprint_mm", {generated.footprint_width_mm, generated.footprint_height_mm}},
          {"covered_fraction", generated.covered_fraction},
          {"inner_covered_fraction", generated.inner_covered_fraction},
          {"reference_points_per_field", generated.fields.front().plan.reference_points_in_part.size()},
          {"points_depth_spread_mm", {{"min", min_spread}, {"mean", sum_spread / n}}},
          {"points_singular_value_ratio_min", min_ratio},
          {"fields_planar_points", planar},
          {"fields_dlt_ready_points", dlt_ready},
          {"seconds", seconds}};
}


// Gives each reference point a projector of the cell that reaches it, counting
// each projector's points; false, having said which point none reaches.
bool assign_point_projectors(const thermocell::Mesh& mesh, const std::vector<thermocell::ProjectorSite>& projectors,
                             thermocell::config::PlanConfig& plan, json& projector_use) {
  const thermocell::ReachModel reach(mesh);
  for (thermocell::config::FieldPlan& field : plan.fields) {
    const thermocell::ProjectorAssignment a = thermocell::assign_projectors(reach, projectors, field.reference_points_in_part);
    if (a.unreached) {
      const Eigen::Vector3d& p = field.reference_points_in_part[a.unreached->point];
      std::cerr << fmt::format("thermocell-plan: no plan for this cell: field {}: reference point {} ({:.1f}, {:.1f}, {:.1f}): {}\n",
                               field.id, a.unreached->point, p.x(), p.y(), p.z(),
                               thermocell::describe_unreached(projectors, a.unreached->per_site));
      return false;
    }
    for (const std::size_t site : a.site_of_point) {
      // A cell of one projector needs no names: the plan stays runnable in any such cell.
      if (projectors.size() > 1) field.reference_projectors.push_back(projectors[site].name);
      projector_use[projectors[site].name] = projector_use.value(projectors[site].name, 0) + 1;
    }
  }
  return true;
}

// The plan file's comment on its grid of fields.
std::string grid_words(const thermocell::GeneratedPlan& generated, const thermocell::PlanRequest& request) {
  return fmt::format("{} x {} grid of {} fields (serpentine), footprint {:.1f} x {:.1f} mm, {} reference points per field.",
                     generated.columns, generated.rows, generated.fields.size(), generated.footprint_width_mm,
                     generated.footprint_height_mm, request.point_columns * request.point_rows);
}

// The part to plan: the template's, or --mesh; a CAD part's tessellation as the
// options set it. False, having said why, when they set it for a mesh file.
bool set_part(thermocell::config::PartConfig& part, const std::string& mesh_file, std::optional<double> chordal_mm,
              std::optional<double> spacing_mm) {
  if (!mesh_file.empty()) {
    part = {};
    part.kind = thermocell::config::PartConfig::Kind::MeshFile;
    part.mesh_file = fs::absolute(mesh_file);
  }
  if ((chordal_mm || spacing_mm) &&
      !(part.kind == thermocell::config::PartConfig::Kind::MeshFile && thermocell::is_cad_file(part.mesh_file))) {
    std::cerr << "thermocell-plan: --chordal-tolerance-mm and --vertex-spacing-mm apply to a STEP or IGES part only\n";
    return false;
  }
  if (chordal_mm) part.tessellation.chordal_tolerance_mm = *chordal_mm;
  if (spacing_mm) part.tessellation.vertex_spacing_mm = *spacing_mm;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"thermocell-plan: cover a part with camera fields and place their laser reference points"};
  std::string mesh_file, template_file, camera_file, out_file, name, points_grid = "3x3";
  double standoff_mm = 550, overlap = 0.1, point_margin = 0.15;
  app.add_option("--mesh", mesh_file,
                 "the part in part coordinates: .stl, .ply, or a STEP (.step, .stp) or IGES (.iges, .igs) file "
                 "(default: the template's part)");
  std::optional<double> chordal_mm, spacing_mm;
  app.add_option("--chordal-tolerance-mm", chordal_mm, "a STEP or IGES part's tessellation: largest distance from its surface")
      ->check(CLI::Range(0.001, 10.0));
  app.add_option("--vertex-spacing-mm", spacing_mm, "a STEP or IGES part's tessellation: vertex spacing (edges up to twice it)")
      ->check(CLI::Range(0.1, 100.0));
  app.add_option("--template", template_file, "plan whose settings (lock-in, robot, material, pose method) to keep");
  app.add_option("--camera", camera_file, "camera intrinsics file (thermocell-camera-v1 or OpenCV)")->required();
  app.add_option("--standoff-mm", standoff_mm, "camera distance along the surface normal")->check(CLI::PositiveNumber);
  app.add_option("--overlap", overlap, "fraction of the image neighbouring fields share")->check(CLI::Range(0.0, 0.5));
  app.add_option("--points", points_grid, "reference points per field as a COLUMNSxROWS grid over the image");
  app.add_option("--point-margin", point_margin, "image fraction at each side kept free of reference points")
      ->check(CLI::Range(0.0, 0.39));
  app.add_option("--name", name, "plan name (default: the template's, or the mesh file's stem)");
  std::string cell_file;
  app.add_option("--cell", cell_file,
                 "cell whose projectors draw the reference points: each point is given one that reaches it "
                 "(exit 3 naming the field and point when none does)");
  app.add_option("-o,--out", out_file, "plan YAML to write")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kBadInput;
  }

  thermocell::PlanRequest request;
  request.standoff_mm = standoff_mm;
  request.overlap = overlap;
  request.point_margin = point_margin;
  const auto points = thermocell::tools::parse_grid(points_grid);
  if (!points) {
    std::cerr << "thermocell-plan: --points: expected COLUMNSxROWS such as 3x3, got '" << points_grid << "'\n";
    return kBadInput;
  }
  std::tie(request.point_columns, request.point_rows) = *points;
  if (mesh_file.empty() && template_file.empty()) {
    std::cerr << "thermocell-plan: give the part: --mesh FILE, or --template PLAN with a part\n";
    return kBadInput;
  }

  thermocell::config::PlanConfig plan = thermocell::config::default_plan_settings();
  thermocell::Mesh mesh;
  std::vector<thermocell::ProjectorSite> projectors;
  try {
    if (!cell_file.empty()) projectors = thermocell::config::projector_sites(thermocell::config::load_cell_projectors(cell_file));
    request.camera = thermocell::config::load_intrinsics(camera_file);
    if (!template_file.empty()) plan = thermocell::config::load_plan(template_file);
    // A POD study holds for the fields it was made of: a new plan has none until its own is run.
    plan.pod.reset();
    if (!set_part(plan.part, mesh_file, chordal_mm, spacing_mm)) return kBadInput;
    mesh = thermocell::config::build_part_mesh(plan.part);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-plan: " << e.what() << "\n";
    return kBadInput;
  }
  if (!name.empty()) {
    plan.name = name;
  } else if (plan.name.empty() || !mesh_file.empty()) {
    plan.name = fs::path(mesh_file.empty() ? template_file : mesh_file).stem().string();
  }

  const auto start = std::chrono::steady_clock::now();
  thermocell::GeneratedPlan generated;
  try {
    generated = thermocell::generate_fields(mesh, request);
  } catch (const std::exception& e) {
    std::cerr << "thermocell-plan: no plan for " << (mesh_file.empty() ? template_file : mesh_file) << ": " << e.what()
              << "\n";
    return kNoPlan;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  plan.fields.clear();
  for (const auto& f : generated.fields) {
    plan.fields.push_back({f.plan.id, f.plan.base_from_cam, f.plan.reference_points_in_part, {}});
  }
  json projector_use = json::object();
  if (!projectors.empty() && !assign_point_projectors(mesh, projectors, plan, projector_use)) return kNoPlan;
  const std::string comment =
      fmt::format("Generated by thermocell-plan from {}: camera {} at {} mm stand-off on the surface normal, overlap {}; ",
                  mesh_file.empty() ? "the part of " + template_file : mesh_file, camera_file, standoff_mm, overlap) +
      grid_words(generated, request) +
      (cell_file.empty() ? "" : fmt::format(" Each point drawn by a projector of {} that reaches it.", cell_file));
  try {
    thermocell::config::save_plan(out_file, plan, comment);
    thermocell::config::load_plan(out_file);  // what the daemon will read must load
  } catch (const std::exception& e) {
    std::cerr << "thermocell-plan: " << e.what() << "\n";
    return kBadInput;
  }
  json summary = summary_of(generated, out_file, seconds);
  if (!projectors.empty()) summary["reference_points_per_projector"] = projector_use;
  std::cout << summary.dump() << "\n";
  return 0;
}
