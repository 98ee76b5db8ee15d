#include "config/plan.hpp"

#include "core/enum_names.hpp"

namespace thermocell::config {

constexpr std::string_view kFieldOrderNames[] = {"as_planned", "spread"};

std::string_view to_string(FieldOrder order) {
  return name_at(kFieldOrderNames, order);
}

constexpr std::string_view kPartConfigKindNames[] = {"mesh", "flat_plate", "cylinder_sector", "dome_sector"};

std::string_view to_string(PartConfig::Kind kind) {
  return name_at(kPartConfigKindNames, kind);
}

constexpr std::string_view kRobotMotionKindNames[] = {"ptp", "lin"};

std::string_view to_string(RobotMotion::Kind kind) {
  return name_at(kRobotMotionKindNames, kind);
}

PlanConfig default_plan_settings() {
  PlanConfig plan;
  plan.material = "CFRP";
  plan.diffusivity_mm2_s = 0.4;
  plan.pose_method = PoseMethod::Pnp;
  plan.field_order = FieldOrder::Spread;
  plan.excitation = {.amplitude_pct = 40, .offset_pct = 50};
  plan.lockin = {{.frequency_hz = 0.4, .transient_periods = 4, .measurement_periods = 5, .frame_rate_hz = 8},
                 {.frequency_hz = 0.1, .transient_periods = 3, .measurement_periods = 3, .frame_rate_hz = 2},
                 {.frequency_hz = 0.05, .transient_periods = 1, .measurement_periods = 3, .frame_rate_hz = 1}};
  plan.frames_per_reference_point = 4;
  return plan;
}

PipelineSettings pipeline_settings(const PlanConfig& plan, std::vector<ProjectorSite> projectors) {
  PipelineSettings s;
  s.pose_method = plan.pose_method;
  for (const auto& step : plan.lockin) s.frequencies_hz.push_back(step.frequency_hz);
  s.laminate = {plan.thickness_mm, plan.conductivity_w_mk, plan.diffusivity_mm2_s};
  s.in_plane_anisotropy = plan.in_plane_anisotropy;
  for (const FieldPlan& f : plan.fields) s.plan_reference_points[f.id] = f.reference_points_in_part;
  s.overlays = plan.overlays;
  s.projectors = std::move(projectors);
  return s;
}

}  // namespace thermocell::config
