#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/clock.hpp"
#include "sim/link_fault.hpp"

#include "sim/scene/thermal_scene.hpp"

// A laser projector on loopback speaking thermocell's default dialect
// (config/projectors/lap-default.yaml): one client at a time, one reply line per
// command line. It blanks when its client disconnects. The thermal scene reads
// what is lit (lit_marks) to render the laser spots.
namespace thermocell::sim {

struct ProjectorSimulatorStatus {
  std::uint64_t commands = 0;
  std::uint64_t errors = 0;      // commands answered with ERR
  std::uint64_t connections = 0;
  std::uint64_t blanks = 0;      // explicit and on disconnect
  bool client_connected = false;
};

class ProjectorSimulator {
 public:
  // `port` 0: the system picks one; port() tells which after start(). `clock`
  // stamps when each mark is lit (its heating grows with the dwell).
  ProjectorSimulator(std::string host, std::uint16_t port, double alignment_residual_mm, const Clock* clock = nullptr);
  ~ProjectorSimulator();
  ProjectorSimulator(const ProjectorSimulator&) = delete;
  ProjectorSimulator& operator=(const ProjectorSimulator&) = delete;

  // Throws Error naming the endpoint when it cannot listen.
  void start();
  void stop();
  std::uint16_t port() const { return port_; }

  std::vector<LitMark> lit_marks() const;
  std::vector<LitPolyline> lit_polylines() const;
  ProjectorSimulatorStatus status() const;

  void set_alignment_residual(double mm);
  // Drops the client's connection, as a projector restarting would.
  void drop_client();
  // Garbage: every command is answered with a line that is no answer of the dialect.
  void set_link_fault(LinkFault fault);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::uint16_t port_ = 0;
};

}  // namespace thermocell::sim
