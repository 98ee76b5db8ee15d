#include "drivers/projector/lap_projector.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/address.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/write.hpp>

#include <algorithm>

#include "core/logging.hpp"

namespace thermocell::drivers {
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

LapProjector::LapProjector(asio::io_context& io, config::ProjectorConfig config, const Clock& clock)
    : io_(io),
      config_(std::move(config)),
      clock_(clock),
      parser_(config_.dialect),
      request_timer_(io),
      reconnect_timer_(io) {}

LapProjector::~LapProjector() {
  ++generation_;
  want_link_ = false;
}

// ---- link ----

void LapProjector::connect(std::function<void(Result<>)> done) {
  const std::uint64_t generation = ++generation_;
  socket_.emplace(io_);
  auto finished = std::make_shared<bool>(false);
  request_timer_.expires_after(std::chrono::milliseconds(config_.timeout_ms));
  request_timer_.async_wait([this, generation, finished, done](const boost::system::error_code& ec) {
    if (ec || *finished || generation != generation_) return;
    *finished = true;
    socket_.reset();
    done(error(FaultStatus::Timeout, "no connection to " + config_.endpoint.to_string() + " within " +
                                          std::to_string(config_.timeout_ms) + " ms"));
  });
  const tcp::endpoint endpoint(asio::ip::make_address(config_.endpoint.host), config_.endpoint.port);
  socket_->async_connect(endpoint, [this, generation, finished, done](const boost::system::error_code& ec) {
    if (*finished || generation != generation_) return;
    *finished = true;
    request_timer_.cancel();
    if (ec) {
      socket_.reset();
      done(error(FaultStatus::Disconnected, "cannot connect to " + config_.endpoint.to_string() + ": " + ec.message()));
      return;
    }
    socket_->set_option(tcp::no_delay(true));
    input_.consume(input_.size());
    done(Done{});
  });
}

void LapProjector::link_failed(const std::string& why) {
  ++generation_;
  if (socket_) {
    boost::system::error_code ignored;
    socket_->close(ignored);
    socket_.reset();
  }
  request_timer_.cancel();
  in_flight_ = false;
  alignment_.reset();  // whatever was checked, a reconnected projector is checked again
  const Fault e = error(FaultStatus::Disconnected, "link to " + config_.endpoint.to_string() + " lost (" + why + ")");
  auto pending = std::move(queue_);
  queue_.clear();
  const bool was_active = state_ == LifecycleState::Active;
  if (state_ != LifecycleState::Unconfigured) state_ = LifecycleState::Error;
  if (was_active) {
    logging::get("projector")->error("{}; reconnecting, the projector blanks itself on link loss", e.to_string());
    if (on_fault_) on_fault_(e);
  }
  for (auto& r : pending) r.done(e);
  if (want_link_) schedule_reconnect();
}

void LapProjector::schedule_reconnect() {
  reconnect_timer_.expires_after(backoff_);
  backoff_ = std::min(backoff_ * 2, std::chrono::milliseconds(5000));
  reconnect_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || !want_link_ || socket_) return;
    configure(clock_.now() + std::chrono::seconds(10), [this](Result<> r) {
      if (r.ok()) {
        ++stats_.reconnects;
        logging::get("projector")->info("link to {} restored and blanked; alignment to be checked again",
                                        config_.endpoint.to_string());
      }
    });
  });
}

// ---- requests ----

void LapProjector::send(std::string line, std::function<void(Result<projector::Reply>)> done) {
  queue_.push_back({std::move(line), std::move(done)});
  pump();
}

void LapProjector::pump() {
  if (in_flight_ || queue_.empty()) return;
  if (!socket_) {
    Request r = std::move(queue_.front());
    queue_.pop_front();
    r.done(error(FaultStatus::Disconnected, "no link to " + config_.endpoint.to_string()));
    pump();
    return;
  }
  in_flight_ = true;
  ++stats_.commands;
  const std::uint64_t generation = generation_;
  auto line = std::make_shared<std::string>(queue_.front().line + config_.dialect.line_end);
  request_timer_.expires_after(std::chrono::milliseconds(config_.timeout_ms));
  request_timer_.async_wait([this, generation, line](const boost::system::error_code& ec) {
    if (ec || generation != generation_) return;
    link_failed("no reply to '" + line->substr(0, line->find_first_of("\r\n")) + "' within " +
                std::to_string(config_.timeout_ms) + " ms");
  });
  asio::async_write(*socket_, asio::buffer(*line), [this, generation, line](const boost::system::error_code& ec, std::size_t) {
    if (generation != generation_) return;
    if (ec) link_failed("write failed: " + ec.message());
  });
  // Replies end with the dialect's line end; its last character delimits the line.
  const char delimiter = config_.dialect.line_end.back();
  asio::async_read_until(*socket_, input_, delimiter, [this, generation](const boost::system::error_code& ec, std::size_t n) {
    if (generation != generation_) return;
    if (ec) {
      link_failed(ec == asio::error::eof ? "the projector closed the connection" : ec.message());
      return;
    }
    std::string text(asio::buffers_begin(input_.data()), asio::buffers_begin(input_.data()) + static_cast<std::ptrdiff_t>(n));
    input_.consume(n);
    while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
    request_timer_.cancel();
    in_flight_ = false;
    Request r = std::move(queue_.front());
    queue_.pop_front();
    const projector::Reply reply = parser_.parse(text);
    if (reply.kind == projector::Reply::Kind::Error) {
      ++stats_.errors;
      r.done(error(FaultStatus::Refused, "'" + r.line + "' refused: error " + std::to_string(reply.code) + " " + reply.text));
    } else if (reply.kind == projector::Reply::Kind::Unknown) {
      ++stats_.errors;
      r.done(error(FaultStatus::ProtocolError, "'" + r.line + "' answered '" + text + "', which the dialect '" +
                                                     config_.dialect.name + "' does not describe"));
    } else {
      r.done(reply);
    }
    pump();
  });
}

void LapProjector::send_all(std::vector<std::string> lines, Completion<> done) {
  // One after the other; the first refusal ends the sequence and blanks, so a half
  // drawn outline never stays lit.
  auto remaining = std::make_shared<std::deque<std::string>>(lines.begin(), lines.end());
  auto step = std::make_shared<std::function<void()>>();
  *step = [this, remaining, step, done = std::move(done)]() mutable {
    if (remaining->empty()) {
      done(Done{});
      *step = nullptr;
      return;
    }
    std::string line = std::move(remaining->front());
    remaining->pop_front();
    send(std::move(line), [this, step, done](Result<projector::Reply> r) mutable {
      if (!r.ok()) {
        const Fault e = r.error();
        if (socket_) send(config_.dialect.blank, [](Result<projector::Reply>) {});
        done(e);
        *step = nullptr;
        return;
      }
      (*step)();
    });
  };
  (*step)();
}

// ---- lifecycle ----

void LapProjector::configure(Deadline, Completion<> done) {
  want_link_ = true;
  if (socket_) {
    blank(clock_.now(), [this, done = std::move(done)](Result<> r) mutable {
      if (r.ok() && state_ != LifecycleState::Active) state_ = LifecycleState::Inactive;
      done(r);
    });
    return;
  }
  connect([this, done = std::move(done)](Result<> connected) mutable {
    if (!connected.ok()) {
      state_ = LifecycleState::Error;
      if (want_link_) schedule_reconnect();
      done(connected);
      return;
    }
    backoff_ = std::chrono::milliseconds(200);
    send(config_.dialect.hello, [this, done = std::move(done)](Result<projector::Reply> hello) mutable {
      if (!hello.ok()) {
        state_ = LifecycleState::Error;
        done(hello.error());
        return;
      }
      version_ = hello.value().text;
      // Blank first: a crash of ours may have left a mark lit.
      send(config_.dialect.blank, [this, done = std::move(done)](Result<projector::Reply> blanked) mutable {
        if (!blanked.ok()) {
          state_ = LifecycleState::Error;
          done(blanked.error());
          return;
        }
        state_ = LifecycleState::Inactive;
        logging::get("projector")->info("projector at {} ({}) connected and blank", config_.endpoint.to_string(), version_);
        done(Done{});
      });
    });
  });
}

void LapProjector::activate(Deadline, Completion<> done) {
  if (state_ != LifecycleState::Inactive) {
    done(error(FaultStatus::InvalidState, std::string("activate in state ") + std::string(to_string(state_))));
    return;
  }
  state_ = LifecycleState::Active;
  done(Done{});
}

void LapProjector::deactivate(Deadline deadline, Completion<> done) {
  blank(deadline, [this, done = std::move(done)](Result<> r) mutable {
    if (state_ == LifecycleState::Active) state_ = LifecycleState::Inactive;
    done(r);
  });
}

void LapProjector::make_safe(Deadline deadline, Completion<> done) {
  if (!socket_) {
    done(error(FaultStatus::Disconnected,
               "no link to " + config_.endpoint.to_string() + ": cannot command a blank; the projector blanks on link loss"));
    return;
  }
  deactivate(deadline, std::move(done));
}

// ---- projection ----

void LapProjector::check_alignment(Deadline, Completion<AlignmentReport> done) {
  send(config_.dialect.alignment, [this, done = std::move(done)](Result<projector::Reply> r) mutable {
    if (!r.ok()) {
      done(r.error());
      return;
    }
    if (r.value().kind != projector::Reply::Kind::Alignment) {
      done(error(FaultStatus::ProtocolError, "the alignment query was answered without a residual: '" + r.value().text + "'"));
      return;
    }
    AlignmentReport report;
    report.residual_mm = r.value().residual_mm;
    report.within_limit = report.residual_mm <= config_.max_alignment_residual_mm;
    alignment_ = report;
    stats_.alignment_residual_mm = report.residual_mm;
    if (!report.within_limit) {
      logging::get("projector")->warn("alignment residual {:.3f} mm above the limit {:.3f} mm: projecting refused until realigned",
                                      report.residual_mm, config_.max_alignment_residual_mm);
    }
    done(report);
  });
}

bool LapProjector::may_project(Completion<>& done) {
  if (state_ != LifecycleState::Active) {
    done(error(FaultStatus::InvalidState, std::string("project in state ") + std::string(to_string(state_))));
    return false;
  }
  if (!alignment_) {
    done(error(FaultStatus::Refused, "alignment to the part not checked since connecting"));
    return false;
  }
  if (!alignment_->within_limit) {
    done(error(FaultStatus::Refused, "alignment residual " + std::to_string(alignment_->residual_mm) +
                                          " mm above the limit " + std::to_string(config_.max_alignment_residual_mm) +
                                          " mm (projector.max_alignment_residual_mm); realign the projector to the jig"));
    return false;
  }
  return true;
}

void LapProjector::project_point(const Eigen::Vector3d& p, Deadline, Completion<> done) {
  if (!may_project(done)) return;
  const std::string& pattern = config_.mark == config::ProjectorConfig::Mark::Cross ? config_.dialect.cross : config_.dialect.circle;
  send_all({projector::format_command(pattern, {{"x", p.x()}, {"y", p.y()}, {"z", p.z()}, {"size", config_.mark_size_mm}})},
           std::move(done));
}

void LapProjector::project_polyline(const std::vector<Eigen::Vector3d>& points, Deadline, Completion<> done) {
  if (!may_project(done)) return;
  if (points.size() < 2) {
    done(error(FaultStatus::Refused, "a polyline needs at least two points"));
    return;
  }
  std::vector<std::string> lines;
  lines.push_back(projector::format_command(config_.dialect.polyline_begin, {{"n", static_cast<double>(points.size())}}));
  for (const auto& p : points) {
    lines.push_back(projector::format_command(config_.dialect.polyline_point, {{"x", p.x()}, {"y", p.y()}, {"z", p.z()}}));
  }
  lines.push_back(config_.dialect.polyline_end);
  send_all(std::move(lines), std::move(done));
}

void LapProjector::blank(Deadline, Completion<> done) {
  send(config_.dialect.blank, [done = std::move(done)](Result<projector::Reply> r) mutable {
    if (!r.ok()) {
      done(r.error());
      return;
    }
    done(Done{});
  });
}

}  // namespace thermocell::drivers
