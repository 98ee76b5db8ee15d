#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/streambuf.hpp>

#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "config/cell.hpp"
#include "drivers/projector.hpp"
#include "protocols/projector_dialect.hpp"

// The laser projector (LAP CAD-PRO class) over TCP, in the configured dialect
// (protocols/projector_dialect.hpp): one command line in flight, one reply line
// per command, each with the configured timeout. It refuses to project until the
// alignment to the jig's reflectors has been checked and is within the limit,
// blanks on stop, make_safe and deactivate, and blanks first after every reconnect.
namespace thermocell::drivers {

struct ProjectorStatistics {
  std::uint64_t commands = 0;
  std::uint64_t errors = 0;
  std::uint64_t reconnects = 0;
  std::optional<double> alignment_residual_mm;
};

// Lives on one event loop: call it from the loop's thread and destroy it only
// after the loop has stopped.
class LapProjector final : public Projector {
 public:
  LapProjector(boost::asio::io_context& io, config::ProjectorConfig config, const Clock& clock);
  ~LapProjector() override;

  std::string_view name() const override { return "projector"; }
  LifecycleState state() const override { return state_; }
  // Connects, asks for the version, blanks.
  void configure(Deadline deadline, Completion<> done) override;
  void activate(Deadline deadline, Completion<> done) override;
  void deactivate(Deadline deadline, Completion<> done) override;
  void make_safe(Deadline deadline, Completion<> done) override;
  void set_fault_handler(std::function<void(const Fault&)> handler) override { on_fault_ = std::move(handler); }

  void check_alignment(Deadline deadline, Completion<AlignmentReport> done) override;
  void project_point(const Eigen::Vector3d& point_in_part, Deadline deadline, Completion<> done) override;
  void project_polyline(const std::vector<Eigen::Vector3d>& points_in_part, Deadline deadline, Completion<> done) override;
  void blank(Deadline deadline, Completion<> done) override;

  ProjectorStatistics statistics() const { return stats_; }
  std::string version() const { return version_; }

 private:
  struct Request {
    std::string line;
    std::function<void(Result<projector::Reply>)> done;
  };
  void connect(std::function<void(Result<>)> done);
  void send(std::string line, std::function<void(Result<projector::Reply>)> done);
  void send_all(std::vector<std::string> lines, Completion<> done);
  void pump();
  void link_failed(const std::string& why);
  void schedule_reconnect();
  Fault error(FaultStatus status, std::string detail) const { return {FaultSource::Projector, status, std::move(detail)}; }
  bool may_project(Completion<>& done);

  boost::asio::io_context& io_;
  config::ProjectorConfig config_;
  const Clock& clock_;
  projector::ReplyParser parser_;
  LifecycleState state_ = LifecycleState::Unconfigured;
  std::function<void(const Fault&)> on_fault_;

  std::optional<boost::asio::ip::tcp::socket> socket_;
  boost::asio::streambuf input_;
  std::deque<Request> queue_;
  bool in_flight_ = false;
  std::uint64_t generation_ = 0;
  // Network timeouts run in real time, like the EKI link's: a peer's replies do not
  // speed up with a simulated clock.
  boost::asio::steady_timer request_timer_;
  boost::asio::steady_timer reconnect_timer_;
  std::chrono::milliseconds backoff_{200};
  bool want_link_ = false;
  std::optional<AlignmentReport> alignment_;
  std::string version_;
  ProjectorStatistics stats_;
};

}  // namespace thermocell::drivers
