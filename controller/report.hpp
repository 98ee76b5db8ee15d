#pragma once

#include <nlohmann/json.hpp>

#include <optional>
#include <vector>

#include "config/plan.hpp"
#include "config/scene.hpp"
#include "controller/reconstruction_pool.hpp"

// report.json (ARCHITECTURE.md "Job directory"): the defects in part coordinates,
// each field's pose method, residuals and error estimates, coverage, timings and
// device statistics. In a dry run the simulator's truth is known, and the report
// says for each reported defect which planted one it is and how far off, which
// planted defects were missed, and each field's pose error on the part.
namespace thermocell::controller {

struct ReportInputs {
  const config::PlanConfig* plan = nullptr;
  const ReconstructionSummary* reconstruction = nullptr;
  std::vector<nlohmann::json> journal;         // the job's records
  nlohmann::json devices = nlohmann::json::object();  // statistics of each device
  const config::SceneConfig* truth = nullptr;  // dry runs: the simulated scene
  double wall_seconds = 0;                     // from start (or resume) to the report
};

nlohmann::json build_report(const ReportInputs& in);

// The planted defects a plan can show: the phase images of its lowest frequency
// reach about two diffusion lengths (ARCHITECTURE.md), deeper ones are not expected.
double detectable_depth_mm(const config::PlanConfig& plan);

}  // namespace thermocell::controller
