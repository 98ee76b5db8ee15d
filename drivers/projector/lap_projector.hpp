#pragma once

#include <boost/asio/io_context.hpp>

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "config/cell.hpp"
#include "drivers/link/request_queue.hpp"
#include "drivers/link/tcp_link.hpp"
#include "drivers/projector.hpp"
#include "protocols/projector_dialect.hpp"

// The laser projector (LAP CAD-PRO class) over TCP, in the configured dialect
// (protocols/projector_dialect.hpp) on the cell's TCP link (drivers/link): one
// command line in flight, one reply line per command, each with the configured
// timeout. It refuses to project until the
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
  // A reply line longer than this is not the dialect's: the link is dropped.
  static constexpr std::size_t kMaxReplyLine = 4096;

  LapProjector(boost::asio::io_context& io, config::ProjectorConfig config, const Clock& clock);
  ~LapProjector() override;

  std::string_view name() const override { return config_.name; }

  void check_alignment(Deadline deadline, Completion<AlignmentReport> done) override;
  void project_point(const Eigen::Vector3d& point_in_part, Deadline deadline, Completion<> done) override;
  void project_polylines(const std::vector<std::vector<Eigen::Vector3d>>& polylines_in_part, Deadline deadline,
                         Completion<> done) override;
  void blank(Deadline deadline, Completion<> done) override;

  ProjectorStatistics statistics() const;
  std::string version() const { return version_; }

 protected:
  // Connects, asks for the version, blanks.
  void on_configure(Deadline deadline, Completion<> done) override;
  void on_deactivate(Deadline deadline, Completion<> done) override;
  void on_make_safe(Deadline deadline, Completion<> done) override;

 private:
  struct Request {
    std::string line;
    std::function<void(Result<projector::Reply>)> done;
    void fail(const Fault& e) { done(e); }
  };
  void hello(Completion<> done);
  void send(std::string line, std::function<void(Result<projector::Reply>)> done);
  void send_all(std::vector<std::string> lines, Completion<> done);
  void on_data(std::string_view bytes);
  void on_line(std::string text);
  void link_down(const std::string& why);
  Fault link_lost(const std::string& why) const;
  Fault error(FaultStatus status, std::string detail) const { return {FaultSource::Projector, status, std::move(detail)}; }
  bool may_project(Completion<>& done);

  config::ProjectorConfig config_;
  projector::ReplyParser parser_;
  TcpLink link_;
  std::string input_;  // bytes of the reply line not yet complete
  RequestQueue<Request> queue_;
  std::optional<AlignmentReport> alignment_;
  std::string version_;
  ProjectorStatistics stats_;
};

}  // namespace thermocell::drivers
