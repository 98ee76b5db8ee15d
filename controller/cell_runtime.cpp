#include "controller/cell_runtime.hpp"

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>

#include <functional>
#include <map>
#include <stdexcept>

#include "controller/version.hpp"
#include "core/logging.hpp"
#include "reconstruction/geometry/frames.hpp"

namespace thermocell::controller {
using nlohmann::json;
using config::DeviceMode;

// The lamp driver as the sequencer sees it; in a dry run it also tells the scene
// the excitation frequency of each lock-in run, the one input the simulated world
// cannot read from the wire (thermal_scene.hpp says why).
class CellRuntime::SceneLamps final : public drivers::Lamps {
 public:
  // The wrapped driver's faults are this device's: its state follows them.
  SceneLamps(drivers::Lamps& lamps, sim::ThermalScene& scene) : lamps_(lamps), scene_(scene) {
    lamps_.set_fault_handler([this](const Fault& f) { raise_fault(f); });
  }
  std::string_view name() const override { return lamps_.name(); }
  void start(const drivers::ExcitationCommand& command, drivers::Deadline d,
             drivers::Completion<drivers::ExcitationStarted> done) override {
    scene_.set_excitation_frequency(command.frequency_hz);
    lamps_.start(command, d, std::move(done));
  }
  void off(drivers::Deadline d, drivers::Completion<drivers::LampReadback> done) override { lamps_.off(d, std::move(done)); }
  drivers::LampReadback last_readback() const override { return lamps_.last_readback(); }
  std::optional<Fault> unconfirmed_off() const override { return lamps_.unconfirmed_off(); }

 protected:
  void on_configure(drivers::Deadline d, drivers::Completion<> done) override { lamps_.configure(d, std::move(done)); }
  void on_activate(drivers::Deadline d, drivers::Completion<> done) override { lamps_.activate(d, std::move(done)); }
  void on_deactivate(drivers::Deadline d, drivers::Completion<> done) override { lamps_.deactivate(d, std::move(done)); }
  void on_make_safe(drivers::Deadline d, drivers::Completion<> done) override { lamps_.make_safe(d, std::move(done)); }

 private:
  drivers::Lamps& lamps_;
  sim::ThermalScene& scene_;
};

namespace {

// A TCP port free on the host now, for an endpoint both sides must know before
// either of them starts (the simulated KRC's EKI server).
std::uint16_t free_tcp_port(const std::string& host) {
  boost::asio::io_context io;
  boost::asio::ip::tcp::acceptor a(io, {boost::asio::ip::make_address(host), 0});
  return a.local_endpoint().port();
}

bool simulated(DeviceMode mode) { return mode == DeviceMode::Simulated; }

}  // namespace

CellRuntime::CellRuntime(boost::asio::io_context& io, const config::CellConfig& cell, const Clock& clock)
    : io_(io), cell_(cell), clock_(clock) {}

CellRuntime::~CellRuntime() {
  if (plc_sim_thread_.joinable()) plc_sim_thread_.join();
  plc_sim_.reset();
  // Drivers before their simulators: a simulator stopping first would look like a fault.
  camera_.reset();
  // The projectors before their bank: their fault handlers call into it.
  projectors_.clear();
  projector_bank_.reset();
  lamps_.reset();
  modbus_lamps_.reset();
  robot_.reset();
  plc_.reset();
  if (camera_sim_) camera_sim_->stop();
  for (const auto& sim : projector_sims_) {
    if (sim) sim->stop();
  }
  if (lamp_sim_) lamp_sim_->stop();
  if (robot_sim_) robot_sim_->stop();
}

void CellRuntime::start() {
  const auto log = logging::get("controller");
  const config::SceneConfig* scene = cell_.scene ? &*cell_.scene : nullptr;
  if (cell_.any_simulated() && scene == nullptr) throw Error(cell_.file.string() + ": simulated devices need simulation.scene");

  // Robot: RSI listens first, so the simulated KRC knows where to send from its first cycle.
  config::RobotLinkConfig link = cell_.robot;
  if (simulated(link.mode) && link.eki_role == config::RobotLinkConfig::EkiRole::Client && link.eki.port == 0) {
    link.eki.port = free_tcp_port(link.eki.host);
  }
  robot_ = std::make_unique<drivers::kuka::KukaRobot>(io_, link, cell_.realtime, clock_);
  if (simulated(link.mode)) {
    robot_->rsi().start();
    sim::RobotSimulatorOptions options;
    options.link = link;
    options.link.rsi.port = robot_->rsi().port();
    options.robot = scene->robot;
    options.error = scene->robot_error;
    options.seed = scene->seed;
    options.home = from_kuka({1000, 0, 1200, 180, 0, 180});
    robot_sim_ = std::make_unique<sim::RobotSimulator>(options, clock_);
    robot_sim_->start();
    log->info("robot: simulated KRC on {} (EKI), RSI every {} ms to {}", link.eki.to_string(), link.rsi_cycle_ms,
              options.link.rsi.to_string());
  }

  config::LampsConfig lamps = cell_.lamps;
  if (simulated(lamps.mode)) {
    sim::LampSimulatorOptions options;
    options.time_constant_s = scene->lamps.time_constant_s;
    lamp_sim_ = std::make_unique<sim::LampSimulator>(lamps.register_map, lamps.endpoint.host, lamps.endpoint.port, clock_, options);
    lamp_sim_->start();
    lamps.endpoint.port = lamp_sim_->port();
    log->info("lamps: simulated power controller on {}", lamps.endpoint.to_string());
  }
  modbus_lamps_ = std::make_unique<drivers::ModbusLamps>(io_, lamps, clock_);

  std::vector<drivers::ProjectorBank::Member> members;
  std::vector<Eigen::Vector3d> projector_origins;
  for (config::ProjectorConfig projector : cell_.projectors) {
    auto& sim = projector_sims_.emplace_back();
    if (simulated(projector.mode)) {
      sim = std::make_unique<sim::ProjectorSimulator>(projector.endpoint.host, projector.endpoint.port,
                                                      scene->projector.alignment_residual_mm, &clock_);
      sim->start();
      projector.endpoint.port = sim->port();
      log->info("projector '{}': simulated on {}", projector.name, projector.endpoint.to_string());
    }
    projector_origins.push_back(projector.position_mm);
    const auto& driver = projectors_.emplace_back(std::make_unique<drivers::LapProjector>(io_, projector, clock_));
    members.push_back({projector.name, driver.get()});
  }
  projector_bank_ = std::make_unique<drivers::ProjectorBank>(std::move(members));

  const CameraIntrinsics& k = cell_.calibration.intrinsics;
  if (simulated(cell_.camera.mode)) {
    sim::SceneSources sources;
    if (robot_sim_) sources.base_from_flange = [this](Clock::time_point t) { return robot_sim_->true_pose_at(t); };
    if (lamp_sim_) sources.lamp_power_pct = [this](Clock::time_point t) { return lamp_sim_->radiated_pct_at(t); };
    // Each simulator's marks and lines, told which projector (its beam's origin and
    // pose error) lit them.
    sources.lit_marks = [this] { return lit_marks(); };
    sources.lit_polylines = [this] { return lit_polylines(); };
    scene_ = std::make_unique<sim::ThermalScene>(*scene, cell_.calibration.flange_from_cam, std::move(sources), clock_,
                                                 projector_origins);
    camera_sim_ = std::make_unique<sim::SimulatedGigECamera>(*scene_, clock_, cell_.camera.device);
    camera_sim_->start();
    log->info("camera: thermal scene '{}' served as a GigE Vision camera on {}", scene->name, cell_.camera.device);
    lamps_ = std::make_unique<SceneLamps>(*modbus_lamps_, *scene_);
  }
  camera_ = std::make_unique<drivers::AravisCamera>(io_, cell_.camera, k.width_px, k.height_px, clock_);
  // After the simulated scene is built (a CAD part takes a second or more to mesh):
  // nothing is sent before the loop runs, and the off's deadline must count from
  // then, not lapse while this constructor works.
  switch_lamps_off();
  start_plc();
}

// Before any device is commanded: a daemon killed mid-run may have left the lamps
// on, and nothing else would switch them off until a Reset. When they do not answer
// yet, their link keeps trying and switches them off the moment it connects
// (ModbusLamps::reconnected).
void CellRuntime::switch_lamps_off() {
  const auto log = logging::get("lamps");
  const auto deadline = clock_.now() + std::chrono::milliseconds(cell_.lamps.response_timeout_ms * 5);
  modbus_lamps_->configure(deadline, [log](drivers::Result<> r) {
    if (r.ok()) {
      log->info("lamps off at start-up, confirmed by the device");
    } else {
      log->error("{}; the lamps are switched off as soon as they answer", r.error().to_string());
    }
  });
}

void CellRuntime::start_plc() {
  plc_ = std::make_unique<drivers::ModbusPlcServer>(io_, cell_.plc, plc_clock_);
  const auto deadline = clock_.now() + std::chrono::seconds(5);
  plc_->configure(deadline, [this, deadline](drivers::Result<> configured) {
    if (!configured.ok()) {
      logging::get("plc")->error("{}; the daemon runs without its PLC link", configured.error().to_string());
      return;
    }
    plc_->activate(deadline, [this](drivers::Result<> activated) {
      if (!activated.ok()) {
        logging::get("plc")->error("{}", activated.error().to_string());
        return;
      }
      if (!simulated(cell_.plc.mode)) return;
      // The simulated PLC beats its heartbeat and closes the interlocks on its own
      // thread: its Modbus calls wait for this loop to answer them.
      plc_sim_ = std::make_unique<sim::PlcSimulator>(cell_.plc.listen.host, plc_->port());
      plc_sim_thread_ = std::thread([this] {
        try {
          plc_sim_->connect();
          plc_sim_->set_interlocks(true, true);
          plc_sim_->start_heartbeat();
        } catch (const std::exception& e) {
          logging::get("plc")->error("the simulated PLC could not connect: {}", e.what());
        }
      });
    });
  });
}

sequencer::Sequencer::Devices CellRuntime::devices() {
  return {*robot_, lamps_ ? *lamps_ : static_cast<drivers::Lamps&>(*modbus_lamps_), *projector_bank_, *camera_};
}

const config::SceneConfig* CellRuntime::truth_scene() const { return scene_ ? &scene_->scene() : nullptr; }

std::optional<Rigid3d> CellRuntime::true_cam_from_part(const sequencer::FieldResult& field) const {
  if (!scene_ || !robot_sim_) return std::nullopt;
  // The robot stands still from in-position to the end of the lock-in: the pose
  // halfway through the first lock-in run stands for the field.
  const Clock::time_point t = field.lockin.empty() ? field.move.in_position_at : field.lockin.front().phase_reference;
  return scene_->true_cam_from_part(t);
}

namespace {

// What every simulated projector shows, each item told its projector's index in the
// cell (its beam's origin and pose error in the scene).
template <class Item>
std::vector<Item> gather(const std::vector<std::unique_ptr<sim::ProjectorSimulator>>& sims,
                         std::vector<Item> (sim::ProjectorSimulator::*shown)() const) {
  std::vector<Item> out;
  for (std::size_t i = 0; i < sims.size(); ++i) {
    if (!sims[i]) continue;
    for (Item item : (*sims[i].*shown)()) {
      item.projector = i;
      out.push_back(std::move(item));
    }
  }
  return out;
}

}  // namespace

std::vector<sim::LitMark> CellRuntime::lit_marks() const { return gather(projector_sims_, &sim::ProjectorSimulator::lit_marks); }

std::vector<sim::LitPolyline> CellRuntime::lit_polylines() const {
  return gather(projector_sims_, &sim::ProjectorSimulator::lit_polylines);
}

std::optional<std::string> CellRuntime::simulate_fault(const std::string& fault, bool on) {
  const sim::LinkFault silent = on ? sim::LinkFault::Silent : sim::LinkFault::None;
  const sim::LinkFault garbage = on ? sim::LinkFault::Garbage : sim::LinkFault::None;
  // Each fault with what sets it; none when the device is not simulated.
  using Action = std::function<void()>;
  const auto when = [](const void* device, Action set) { return device != nullptr ? std::move(set) : Action(); };
  const std::map<std::string, Action> faults = {
      {"lamp_over_temperature", when(lamp_sim_.get(), [&] { lamp_sim_->set_over_temperature(on); })},
      {"lamps_silent", when(lamp_sim_.get(), [&] { lamp_sim_->set_link_fault(silent); })},
      {"lamps_garbage", when(lamp_sim_.get(), [&] { lamp_sim_->set_link_fault(garbage); })},
      {"lamps_drop", when(lamp_sim_.get(), [&] { if (on) lamp_sim_->drop_clients(); })},
      {"lamps_ignore_off", when(lamp_sim_.get(), [&] { lamp_sim_->set_ignore_off(on); })},
      {"camera_vanish", when(camera_sim_.get(), [&] { on ? camera_sim_->stop() : camera_sim_->start(); })},
      // Every GVSP packet lost: the camera answers its registers and sends no frame.
      {"camera_freeze", when(camera_sim_.get(), [&] { camera_sim_->set_packet_loss(on ? 1.0 : 0.0); })},
      // The cell's first projector: in a cell of several, what one failing does is the same for each.
      {"projector_drop", when(projector_simulator(0), [&] { if (on) projector_simulator(0)->drop_client(); })},
      {"projector_silent", when(projector_simulator(0), [&] { projector_simulator(0)->set_link_fault(silent); })},
      {"projector_garbage", when(projector_simulator(0), [&] { projector_simulator(0)->set_link_fault(garbage); })},
      {"robot_estop", when(robot_sim_.get(), [&] { robot_sim_->set_estop(on); })},
      {"robot_silent", when(robot_sim_.get(), [&] { robot_sim_->set_link_fault(silent); })},
      {"robot_garbage", when(robot_sim_.get(), [&] { robot_sim_->set_link_fault(garbage); })},
      {"robot_drop", when(robot_sim_.get(), [&] { if (on) robot_sim_->drop_eki(); })},
      {"plc_heartbeat_loss", when(plc_sim_.get(), [&] { on ? plc_sim_->stop_heartbeat() : plc_sim_->start_heartbeat(); })},
      // A bug in an event-loop handler, as thermocelld meets one (daemon.cpp): only
      // in a dry run, where the PLC is simulated.
      {"handler_exception", when(plc_sim_.get(), [&] {
         if (on) boost::asio::post(io_, [] { throw std::logic_error("a simulated handler failure (dry-run fault handler_exception)"); });
       })},
  };
  const auto it = faults.find(fault);
  if (it == faults.end() || !it->second) {
    std::string names;
    for (const auto& [name, set] : faults) names += (names.empty() ? "" : ", ") + name;
    return "no simulated device for '" + fault + "' (" + names + ")";
  }
  it->second();
  logging::get("controller")->warn("dry run: simulated fault {} {}", fault, on ? "on" : "off");
  return std::nullopt;
}

json CellRuntime::statistics() const {
  json out;
  if (robot_) {
    const auto s = robot_->statistics();
    out["robot"] = {{"rsi_packets", s.rsi.packets},       {"rsi_late_replies", s.rsi.late_replies},
                    {"rsi_missed_cycles", s.rsi.missed_cycles}, {"rsi_parse_errors", s.rsi.parse_errors},
                    {"rsi_max_robot_delay", s.rsi.max_robot_delay}, {"rsi_silences", s.rsi.silences},
                    {"rsi_realtime", s.rsi.realtime},      {"eki_connections", s.eki_connections},
                    {"eki_link_drops", s.eki_link_drops},  {"moves", s.moves_done},
                    {"rsi_foreign_packets", s.rsi.foreign_packets}, {"eki_refused_peers", s.eki_refused_peers},
                    {"state", std::string(drivers::to_string(robot_->state()))}};
  }
  if (camera_) {
    const auto s = camera_->statistics();
    out["camera"] = {{"frames_last_stream", s.stream.frames}, {"lost_last_stream", s.stream.lost},
                     {"aravis_completed", s.completed},    {"aravis_failures", s.failures},
                     {"underruns", s.underruns},           {"resent_packets", s.resent_packets},
                     {"missing_packets", s.missing_packets}, {"reconnects", s.reconnects},
                     {"packet_size", s.packet_size},       {"clock_rate", s.clock_rate},
                     {"state", std::string(drivers::to_string(camera_->state()))}};
  }
  if (!projectors_.empty()) {
    // The bank as one device (sums, and the largest residual: the reference error
    // the report's pose figures assume), and each projector by name.
    json bank = {{"commands", 0}, {"errors", 0}, {"reconnects", 0}}, members = json::array();
    std::optional<double> largest;
    for (const auto& projector : projectors_) {
      const auto s = projector->statistics();
      json m = {{"name", std::string(projector->name())}, {"commands", s.commands}, {"errors", s.errors},
                {"reconnects", s.reconnects}, {"state", std::string(drivers::to_string(projector->state()))}};
      if (s.alignment_residual_mm) {
        m["alignment_residual_mm"] = *s.alignment_residual_mm;
        largest = std::max(largest.value_or(0.0), *s.alignment_residual_mm);
      }
      for (const char* key : {"commands", "errors", "reconnects"}) bank[key] = bank[key].get<std::uint64_t>() + m[key].get<std::uint64_t>();
      members.push_back(std::move(m));
    }
    if (largest) bank["alignment_residual_mm"] = *largest;
    bank["members"] = std::move(members);
    out["projector"] = std::move(bank);
  }
  if (modbus_lamps_) {
    const auto r = modbus_lamps_->last_readback();
    out["lamps"] = {{"last_commanded_pct", r.commanded_pct}, {"last_measured_pct", r.measured_pct},
                    {"over_temperature", r.over_temperature}, {"device_fault", r.device_fault},
                    {"state", std::string(drivers::to_string(modbus_lamps_->state()))}};
  }
  if (plc_) out["plc"] = {{"state", std::string(drivers::to_string(plc_->state()))}, {"heartbeat_stale", plc_->heartbeat_stale()}};
  if (lamp_sim_) out["lamps"]["simulator_telegrams"] = lamp_sim_->telegrams();
  if (robot_sim_) {
    const auto s = robot_sim_->status();
    out["robot"]["simulator_rsi_delay"] = s.rsi_delay;
    out["robot"]["simulator_rsi_timed_out"] = s.rsi_timed_out;
  }
  if (scene_) {
    const auto s = scene_->statistics();
    out["scene"] = {{"frames_rendered", s.frames}, {"field_builds", s.field_builds}, {"last_frame_ms", s.last_frame_ms}};
  }
  return out;
}

json CellRuntime::setup() const {
  const auto endpoint = [](const config::Endpoint& e) { return e.host + ":" + std::to_string(e.port); };
  const auto mode = [](config::DeviceMode m) { return std::string(config::to_string(m)); };
  json devices;
  devices["robot"] = {{"mode", mode(cell_.robot.mode)}, {"eki", endpoint(cell_.robot.eki)}, {"rsi", endpoint(cell_.robot.rsi)},
                      {"rsi_cycle_ms", cell_.robot.rsi_cycle_ms}, {"rsi_sensor_type", cell_.robot.rsi_sensor_type}};
  devices["lamps"] = {{"mode", mode(cell_.lamps.mode)}, {"endpoint", endpoint(cell_.lamps.endpoint)},
                      {"profile", std::string(config::to_string(cell_.lamps.profile))},
                      {"register_map_file", cell_.lamps.register_map_file.string()}};
  devices["projectors"] = json::array();
  for (const auto& p : cell_.projectors) {
    devices["projectors"].push_back({{"name", p.name}, {"mode", mode(p.mode)}, {"endpoint", endpoint(p.endpoint)},
                                     {"dialect_file", p.dialect_file.string()},
                                     {"max_alignment_residual_mm", p.max_alignment_residual_mm}});
  }
  json camera = {{"mode", mode(cell_.camera.mode)}, {"device", cell_.camera.device}};
  if (camera_) camera["features"] = camera_->recorded_features();
  devices["camera"] = std::move(camera);
  devices["plc"] = {{"mode", mode(cell_.plc.mode)}, {"listen", endpoint(cell_.plc.listen)}};
  return {{"daemon", std::string("thermocelld ") + kVersion},
          {"cell", cell_.name},
          {"cell_file", cell_.file.string()},
          {"calibration", {{"intrinsics_file", cell_.calibration.intrinsics_file.string()},
                           {"hand_eye_file", cell_.calibration.hand_eye_file.string()}}},
          {"devices", std::move(devices)}};
}

}  // namespace thermocell::controller
