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
  nlohmann::json setup;                        // CellRuntime::setup(): what ran the job, for the record
  const config::SceneConfig* truth = nullptr;  // dry runs: the simulated scene
  double wall_seconds = 0;                     // from start (or resume) to the report
};

nlohmann::json build_report(const ReportInputs& in);

// The detection capability the report states: the plan's POD study (config::
// PodCapability), per insert kind and depth band its a90/95; without a study, a
// statement that none is stated (source "none").
nlohmann::json detection_capability(const config::PlanConfig& plan);

// The 1D model's prediction of what the job could show (no capability: no sample,
// confidence or false-call rate; the grader falls back on it for a report whose
// plan has no POD study): per reference insert kind
// (reconstruction/model/thermal.hpp), the deepest depth at which a wide insert's phase
// contrast reaches the defect threshold of one of the layers (5 sigma of that
// layer's measured noise, or the detector's floor), by the layered 1D model of the
// plan's laminate. A part of unknown thickness is taken as thick (ten diffusion
// lengths of the lowest frequency).
nlohmann::json detectability_claims(const config::PlanConfig& plan, const ReconstructionSummary& reconstruction);

}  // namespace thermocell::controller
