#pragma once

#include <boost/asio/io_context.hpp>

#include <memory>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "config/cell.hpp"
#include "core/clock.hpp"
#include "drivers/camera/aravis_camera.hpp"
#include "drivers/kuka/kuka_robot.hpp"
#include "drivers/lamps/modbus_lamps.hpp"
#include "drivers/plc/modbus_plc_server.hpp"
#include "drivers/projector/lap_projector.hpp"
#include "drivers/projector/projector_bank.hpp"
#include "sequencer/sequencer.hpp"
#include "sim/lamps/lamp_simulator.hpp"
#include "sim/plc/plc_simulator.hpp"
#include "sim/projector/projector_simulator.hpp"
#include "sim/robot/robot_simulator.hpp"
#include "sim/scene/simulated_camera.hpp"
#include "sim/scene/thermal_scene.hpp"

// The composition root of the cell's devices: one driver per device, and for every
// device the cell file marks `simulated` its simulator, started on loopback before
// the driver connects, so the driver speaks the same wire protocol to it as to the
// hardware. With a simulated camera the thermal scene renders from the simulated
// robot's true pose, the lamp simulator's radiated power and what the projector
// simulator lights.
namespace thermocell::controller {

class CellRuntime {
 public:
  // `clock`: the daemon's (scaled in dry runs). Nothing is opened before start().
  CellRuntime(boost::asio::io_context& io, const config::CellConfig& cell, const Clock& clock);
  ~CellRuntime();
  CellRuntime(const CellRuntime&) = delete;
  CellRuntime& operator=(const CellRuntime&) = delete;

  // Starts the simulators and creates the drivers; binds the PLC server (its
  // configure and activate complete on the loop). Throws Error naming the device
  // and endpoint that failed.
  void start();

  sequencer::Sequencer::Devices devices();
  drivers::PlcLink& plc() { return *plc_; }

  // Every device's counters (RSI late cycles, frames lost, lamp read-back, ...), on the loop.
  nlohmann::json statistics() const;
  // What the job's record names (report "setup"): the daemon's version, the cell,
  // each device's mode, address and identity (the camera's model and serial as it
  // reported them), and the calibration and device files, on the loop.
  nlohmann::json setup() const;
  drivers::LampReadback lamp_readback() const { return modbus_lamps_->last_readback(); }
  std::optional<Fault> lamps_unconfirmed_off() const { return modbus_lamps_->unconfirmed_off(); }

  // Dry runs: a fault of a simulated device, on (or off again), for fault drills
  // and the end-to-end tests: lamp_over_temperature, lamps_silent, lamps_garbage,
  // lamps_drop, camera_vanish, camera_freeze, projector_drop, projector_silent,
  // projector_garbage, robot_estop, robot_silent, robot_garbage, robot_drop,
  // plc_heartbeat_loss. Returns why it cannot (naming the known ones), or nothing.
  std::optional<std::string> simulate_fault(const std::string& fault, bool on);

  // Dry runs (a simulated camera): the scene and the camera's true pose during a field.
  const config::SceneConfig* truth_scene() const;
  std::optional<Rigid3d> true_cam_from_part(const sequencer::FieldResult& field) const;
  sim::ThermalScene* scene() { return scene_.get(); }
  sim::RobotSimulator* robot_simulator() { return robot_sim_.get(); }
  sim::LampSimulator* lamp_simulator() { return lamp_sim_.get(); }
  // The simulator of the cell's i-th projector; nullptr when it is hardware (or there is none).
  sim::ProjectorSimulator* projector_simulator(std::size_t i = 0) const {
    return i < projector_sims_.size() ? projector_sims_[i].get() : nullptr;
  }
  // What every simulated projector lights as marks and draws as lines, each with its projector's index.
  std::vector<sim::LitMark> lit_marks() const;
  std::vector<sim::LitPolyline> lit_polylines() const;
  drivers::ProjectorBank& projectors() { return *projector_bank_; }
  sim::SimulatedGigECamera* camera_simulator() { return camera_sim_.get(); }
  // The camera's newest frame for the live page, from any thread; null before the first.
  std::shared_ptr<const drivers::LiveFrame> live_frame() const { return camera_ ? camera_->live_frame() : nullptr; }

 private:
  class SceneLamps;
  void start_plc();
  void switch_lamps_off();

  boost::asio::io_context& io_;
  config::CellConfig cell_;
  const Clock& clock_;
  // The PLC is a real-time peer whatever the daemon's clock: its heartbeat timeout
  // is wall time (a PLC cycle does not speed up in a dry run).
  SteadyClock plc_clock_;

  std::unique_ptr<sim::RobotSimulator> robot_sim_;
  std::unique_ptr<sim::LampSimulator> lamp_sim_;
  std::vector<std::unique_ptr<sim::ProjectorSimulator>> projector_sims_;  // per projector; null: hardware
  std::unique_ptr<sim::ThermalScene> scene_;
  std::unique_ptr<sim::SimulatedGigECamera> camera_sim_;
  std::unique_ptr<sim::PlcSimulator> plc_sim_;
  std::thread plc_sim_thread_;

  std::unique_ptr<drivers::kuka::KukaRobot> robot_;
  std::unique_ptr<drivers::ModbusLamps> modbus_lamps_;
  std::unique_ptr<drivers::Lamps> lamps_;  // modbus_lamps_, told to the scene in dry runs
  std::vector<std::unique_ptr<drivers::LapProjector>> projectors_;  // in the cell's order
  std::unique_ptr<drivers::ProjectorBank> projector_bank_;
  std::unique_ptr<drivers::AravisCamera> camera_;
  std::unique_ptr<drivers::ModbusPlcServer> plc_;
};

}  // namespace thermocell::controller
