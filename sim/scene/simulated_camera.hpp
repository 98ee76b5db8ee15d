#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>
#include <thread>

#include "core/clock.hpp"
#include "sim/scene/thermal_scene.hpp"

// The thermal scene served as a GigE Vision camera on loopback, through Aravis'
// in-process GigE Vision fake camera (arv_gv_fake_camera_new_full): the camera
// driver talks GVCP and GVSP to it exactly as to a real camera. Each frame the
// fake camera sends is rendered by the scene at the clock's now.
//
// The GenICam description is Aravis' own fake-camera XML (taken from the installed
// library, so its registers always match) plus a ThermalControl category with the
// features a thermal camera's configuration sets: IRFormat (as on FLIR cameras).
// GVCP uses the fixed port 3956: one simulated camera per address at a time.
namespace thermocell::sim {

class SimulatedGigECamera {
 public:
  SimulatedGigECamera(ThermalScene& scene, const Clock& clock, std::string address = "127.0.0.1",
                      std::string serial = "THERMOCELL-SIM");
  ~SimulatedGigECamera();
  SimulatedGigECamera(const SimulatedGigECamera&) = delete;
  SimulatedGigECamera& operator=(const SimulatedGigECamera&) = delete;

  // Starts answering on the address; throws Error when the fake camera cannot start.
  void start();
  // The camera vanishes (power cut, cable pulled): no more answers, no frames.
  void stop();
  bool running() const { return camera_ != nullptr; }
  // GVSP packets dropped on purpose, 0..1 (Aravis' gvsp-lost-ratio).
  void set_packet_loss(double ratio);
  // The sensor region's width changed under the driver (another GigE Vision client,
  // a firmware reset): frames go out with it. 0 restores the scene's width.
  void set_region_width(int width);
  const std::string& address() const { return address_; }
  const std::string& serial() const { return serial_; }
  std::uint64_t frames_rendered() const { return frames_.load(); }
  // Called by Aravis' fake-camera thread for every frame (with the buffer to fill).
  void render_into(void* arv_buffer);

  // How far behind real time the exposure schedule may fall (simulated_camera.cpp).
  static constexpr std::chrono::milliseconds kMaxExposureLag{500};

 private:
  ThermalScene& scene_;
  const Clock& clock_;
  std::string address_;
  std::string serial_;
  std::filesystem::path genicam_file_;
  void* camera_ = nullptr;  // ArvGvFakeCamera
  double packet_loss_ = 0;
  std::atomic<std::uint64_t> frames_{0};
  double clock_scale_ = 1;  // clock seconds per real second
  std::thread watcher_;
  std::atomic<bool> watching_{false};
  std::atomic<std::uint64_t> acquisitions_{0};  // acquisition starts seen by watcher_
  // The fake-camera thread only (render_into).
  std::uint64_t acquisition_ = 0;
  std::uint32_t period_us_ = 0;
  std::uint64_t last_exposure_ns_ = 0;
};

// Aravis' fake-camera GenICam XML with the ThermalControl category added.
std::string thermal_genicam_xml();

}  // namespace thermocell::sim
