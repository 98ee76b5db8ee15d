#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/cell.hpp"
#include "controller/cell_runtime.hpp"
#include "controller/job_recorder.hpp"
#include "controller/job_store.hpp"
#include "controller/mqtt_publisher.hpp"
#include "controller/reconstruction_pool.hpp"
#include "controller/web_board.hpp"
#include "sequencer/sequencer.hpp"

// What the operator (thermocellctl over the operator socket) and the PLC command:
// the sequencer, the job it runs, and the job store. Every request is a JSON
// object {"command": NAME, ...}; every answer {"ok": bool, "error": "...", ...}.
//   status                            state, field, progress, job, stop reason
//   reset | stop | hold | unhold | abort | clear
//   start  {"plan": "1" | NAME | FILE}  a new job of the plan (needs Idle)
//   resume {"job": ID}                  the fields of job ID not yet complete (needs Idle)
//   jobs                              every job in the store
//   job    {"job": ID}                  one job's summary and report
//   project {"job": ID, "defect": N | "all": true | "off": true}
//                                     a job's defect outlines drawn on the part (needs Idle or Complete)
//   simulate {"fault": NAME, "on": bool}  dry runs: a simulated device's fault (cell_runtime.hpp)
// Start, Reset and Unhold need the PLC's interlocks closed (door, safety circuit).
// Runs on the loop; the PLC's commands arrive there too.
namespace thermocell::controller {

class CellController {
 public:
  CellController(boost::asio::io_context& io, const config::CellConfig& cell, CellRuntime& runtime, const Clock& clock);
  ~CellController();

  // A command's outcome: the PLC's result code and the JSON the operator sees.
  struct Answer {
    plc::CommandResult result = plc::CommandResult::Accepted;
    nlohmann::json body;
  };

  // The live page's board: each job's model goes to it as it grows. Before the first job.
  void show_on(WebBoard& board) { board_ = &board; }

  nlohmann::json handle(const nlohmann::json& request);
  nlohmann::json status() const;
  PackMlState state() const { return sequencer_.status().state; }
  sequencer::Sequencer& sequencer() { return sequencer_; }

 private:
  Answer command(PackMlCommand command);
  Answer start(const std::string& plan_reference);
  Answer resume(const std::string& job_id);
  // The PLC's Resume: the newest resumable job of the plan with this number.
  Answer resume_plan(int plan_number);
  Answer run_job(std::unique_ptr<Job> job, const config::PlanConfig& plan, bool resumed);
  Answer project(const nlohmann::json& request);
  nlohmann::json jobs() const;
  nlohmann::json job(const std::string& job_id) const;
  std::optional<std::string> interlock_problem() const;
  std::optional<std::string> job_start_problem() const;
  plc::CommandResult plc_command(const drivers::PlcRequest& request);
  void publish();
  // The state (and, at Complete, the job's result) to the plant's MQTT broker.
  void publish_to_plant(const sequencer::SequencerStatus& s);
  void plc_heartbeat_lost(const Fault& e);

  boost::asio::io_context& io_;
  const config::CellConfig& cell_;
  CellRuntime& runtime_;
  const Clock& clock_;
  JobStore store_;
  sequencer::Sequencer sequencer_;
  boost::asio::steady_timer publish_timer_;
  std::unique_ptr<MqttPublisher> mqtt_;  // when the cell names plant.mqtt
  WebBoard* board_ = nullptr;
  bool heartbeat_warned_ = false;  // once per stale period of an idle cell
  // The outlines last sent to the projector: job, defects, and "drawing", "lit",
  // "blank" or "failed" with the error. Null when nothing was projected.
  nlohmann::json projection_;

  // The job being run, or the last one; replaced by the next Start or resume.
  // The reconstruction is destroyed first: it joins its workers.
  std::optional<config::PlanConfig> plan_;
  std::unique_ptr<Job> job_;
  std::unique_ptr<StoreRecorder> recorder_;
  std::unique_ptr<ReconstructionPool> reconstruction_;
  // Pools replaced while still building (a Completing timeout, then a new job): kept
  // until they are idle, so that the loop never joins a model build. Their builds own
  // what they use; their completions find their recorder gone and record nothing.
  std::vector<std::unique_ptr<ReconstructionPool>> retired_;
};

}  // namespace thermocell::controller
