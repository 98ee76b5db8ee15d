#include "drivers/projector/lap_projector.hpp"


#include <algorithm>

#include "core/logging.hpp"

namespace thermocell::drivers {
namespace asio = boost::asio;

namespace {

TcpLinkSettings link_settings(const config::ProjectorConfig& c) {
  TcpLinkSettings s = TcpLinkSettings::to("projector", FaultSource::Projector, c.endpoint, std::chrono::milliseconds(c.timeout_ms));
  s.backoff_initial = std::chrono::milliseconds(200);
  return s;
}

}  // namespace

// The link's timers run in real time (tcp_link.hpp), and nothing else here waits.
// The projector's commands carry no deadline of their own: each reply is bounded
// by timeout_ms, and a projector that does not answer in time is dropped.
LapProjector::LapProjector(asio::io_context& io, config::ProjectorConfig config, const Clock& clock)
    : config_((config.check(), std::move(config))),
      parser_(config_.dialect),
      link_(io, link_settings(config_)),
      queue_(io, clock, link_, {1, std::chrono::milliseconds(config_.timeout_ms)},
             {.send =
                  [this](RequestQueue<Request>::Id, Request& r) {
                    const Result<> sent = link_.send(r.line + config_.dialect.line_end);
                    if (sent.ok()) ++stats_.commands;
                    return sent;
                  },
               .expired =
                   [this](RequestQueue<Request>::Id, Request r, const Fault&) {
                     const std::string why = "no reply to '" + r.line + "' within " + std::to_string(config_.timeout_ms) + " ms";
                     r.fail(link_lost(why));
                     link_.drop(why);
                   }}) {
  link_.set_handlers({[this] {
                        // Reconnected: greeted and blanked before anything else is sent.
                        hello([this](Result<> r) {
                          if (!r.ok()) return;
                          ++stats_.reconnects;
                          recovered();
                          logging::get("projector")->info("link to {} restored and blanked; alignment to be checked again",
                                                          config_.endpoint.to_string());
                        });
                      },
                      [this](std::string_view bytes) { on_data(bytes); },
                      [this](const std::string& why) { link_down(why); }});
}

LapProjector::~LapProjector() { link_.close(); }

ProjectorStatistics LapProjector::statistics() const { return stats_; }

// ---- link ----

Fault LapProjector::link_lost(const std::string& why) const {
  return error(FaultStatus::Disconnected, "link to " + config_.endpoint.to_string() + " lost (" + why + ")");
}

void LapProjector::link_down(const std::string& why) {
  input_.clear();
  alignment_.reset();  // whatever was checked, a reconnected projector is checked again
  const Fault e = link_lost(why);
  if (state() == LifecycleState::Active) {
    logging::get("projector")->error("{}; reconnecting, the projector blanks itself on link loss", e.to_string());
  }
  raise_fault(e, Notify::IfActive);
  queue_.fail_all(e);
}

// ---- requests ----

void LapProjector::send(std::string line, std::function<void(Result<projector::Reply>)> done) {
  queue_.push({std::move(line), std::move(done)}, Clock::time_point::max());
}

void LapProjector::on_data(std::string_view bytes) {
  // Replies end with the dialect's line end; its last character delimits the line.
  const char delimiter = config_.dialect.line_end.back();
  for (const char c : bytes) {
    if (c != delimiter) {
      input_.push_back(c);
      if (input_.size() > kMaxReplyLine) {
        ++stats_.errors;
        link_.drop("a reply line longer than " + std::to_string(kMaxReplyLine) + " bytes");
        return;
      }
      continue;
    }
    std::string text = std::move(input_);
    input_.clear();
    while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
    const std::uint64_t generation = link_.generation();
    on_line(std::move(text));
    if (generation != link_.generation()) return;  // the line's handler dropped or replaced the link
  }
}

void LapProjector::on_line(std::string text) {
  const auto id = queue_.oldest();
  if (!id) {
    ++stats_.errors;
    logging::get("projector")->warn("projector at {} sent '{}' with no command waiting; ignored", config_.endpoint.to_string(),
                                    text.substr(0, 120));
    return;
  }
  queue_.answer(*id, [&](Request& r) {
    const projector::Reply reply = parser_.parse(text);
    if (reply.kind == projector::Reply::Kind::Error) {
      ++stats_.errors;
      r.done(error(FaultStatus::Refused, "'" + r.line + "' refused: error " + std::to_string(reply.code) + " " + reply.text));
    } else if (reply.kind == projector::Reply::Kind::Unknown) {
      ++stats_.errors;
      r.done(error(FaultStatus::ProtocolError, "'" + r.line + "' answered '" + text.substr(0, 120) +
                                                    "', which the dialect '" + config_.dialect.name + "' does not describe"));
    } else {
      r.done(reply);
    }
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
        if (link_.up()) send(config_.dialect.blank, [](Result<projector::Reply>) {});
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

void LapProjector::hello(Completion<> done) {
  send(config_.dialect.hello, [this, done = std::move(done)](Result<projector::Reply> hello) mutable {
    if (!hello.ok()) {
      done(hello.error());
      return;
    }
    version_ = hello.value().text;
    // Blank first: a crash of ours may have left a mark lit.
    send(config_.dialect.blank, [done = std::move(done)](Result<projector::Reply> blanked) mutable {
      if (!blanked.ok()) {
        done(blanked.error());
        return;
      }
      done(Done{});
    });
  });
}

void LapProjector::on_configure(Deadline deadline, Completion<> done) {
  if (link_.up()) {
    blank(deadline, std::move(done));
    return;
  }
  link_.open([this, done = std::move(done)](Result<> connected) mutable {
    if (!connected.ok()) {
      done(connected);  // the link keeps trying in the background
      return;
    }
    hello([this, done = std::move(done)](Result<> r) mutable {
      if (r.ok()) {
        logging::get("projector")->info("projector at {} ({}) connected and blank", config_.endpoint.to_string(), version_);
      }
      done(std::move(r));
    });
  });
}

void LapProjector::on_deactivate(Deadline deadline, Completion<> done) { blank(deadline, std::move(done)); }

void LapProjector::on_make_safe(Deadline deadline, Completion<> done) {
  if (!link_.up()) {
    done(error(FaultStatus::Disconnected,
               "no link to " + config_.endpoint.to_string() + ": cannot command a blank; the projector blanks on link loss"));
    return;
  }
  blank(deadline, std::move(done));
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
      logging::get("projector")->warn("{}: alignment residual {:.3f} mm above the limit {:.3f} mm: projecting refused until realigned",
                                      config_.name, report.residual_mm, config_.max_alignment_residual_mm);
    } else {
      logging::get("projector")->info("{}: aligned to the jig, residual {:.3f} mm (limit {:.3f} mm)", config_.name,
                                      report.residual_mm, config_.max_alignment_residual_mm);
    }
    done(report);
  });
}

bool LapProjector::may_project(Completion<>& done) {
  // The link first: a projector that dropped is Error, and the reason is the link.
  if (!link_.up()) {
    done(error(FaultStatus::Disconnected, "no link to " + config_.endpoint.to_string()));
    return false;
  }
  if (state() != LifecycleState::Active) {
    done(error(FaultStatus::InvalidState, std::string("project in state ") + std::string(to_string(state()))));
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

void LapProjector::project_polylines(const std::vector<std::vector<Eigen::Vector3d>>& polylines, Deadline,
                                     Completion<> done) {
  if (!may_project(done)) return;
  std::vector<std::string> lines{config_.dialect.blank};
  for (const auto& points : polylines) {
    if (points.size() < 2) {
      done(error(FaultStatus::Refused, "a polyline needs at least two points"));
      return;
    }
    lines.push_back(projector::format_command(config_.dialect.polyline_begin, {{"n", static_cast<double>(points.size())}}));
    for (const auto& p : points) {
      lines.push_back(projector::format_command(config_.dialect.polyline_point, {{"x", p.x()}, {"y", p.y()}, {"z", p.z()}}));
    }
    lines.push_back(config_.dialect.polyline_end);
  }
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
