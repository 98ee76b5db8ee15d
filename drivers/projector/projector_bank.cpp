#include "drivers/projector/projector_bank.hpp"

#include <optional>
#include <stdexcept>
#include <utility>

namespace thermocell::drivers {

ProjectorBank::ProjectorBank(std::vector<Member> members) : members_(std::move(members)) {
  if (members_.empty()) throw std::invalid_argument("a projector bank needs at least one projector");
  for (const Member& m : members_) {
    m.device->set_fault_handler([this, &m](const Fault& f) { raise_fault(named(m, f)); });
  }
}

Fault ProjectorBank::named(const Member& m, Fault fault) const {
  if (members_.size() > 1) fault.detail = "projector '" + m.name + "': " + fault.detail;
  return fault;
}

Projector* ProjectorBank::member(std::string_view name) {
  if (members_.size() == 1) return members_.front().device;
  for (const Member& m : members_) {
    if (m.name == name) return m.device;
  }
  return nullptr;
}

void ProjectorBank::each(std::size_t index, Step step, Deadline deadline, bool keep_going, std::vector<Fault> failures,
                         Completion<> done) {
  if (index == members_.size()) {
    if (failures.empty()) {
      done(Done{});
    } else if (failures.size() == 1) {
      done(failures.front());
    } else {
      std::string all;
      for (const Fault& f : failures) all += (all.empty() ? "" : "; ") + f.to_string();
      done(Fault{FaultSource::Projector, FaultStatus::DeviceFault, all});
    }
    return;
  }
  const Member& m = members_[index];
  (m.device->*step)(deadline,
       [this, index, step, deadline, keep_going, failures = std::move(failures), done = std::move(done)](Result<> r) mutable {
         if (!r.ok()) {
           const Fault f = named(members_[index], r.error());
           if (!keep_going) {
             done(f);
             return;
           }
           failures.push_back(f);
         }
         each(index + 1, step, deadline, keep_going, std::move(failures), std::move(done));
       });
}

void ProjectorBank::on_configure(Deadline deadline, Completion<> done) {
  each(0, &Projector::configure, deadline, false, {}, std::move(done));
}

void ProjectorBank::on_activate(Deadline deadline, Completion<> done) {
  each(0, &Projector::activate, deadline, false, {}, std::move(done));
}

void ProjectorBank::on_deactivate(Deadline deadline, Completion<> done) {
  each(0, &Projector::deactivate, deadline, true, {}, std::move(done));
}

// Every member, whatever one of them answered: a dark projector beside one that
// failed to blank is still worth having.
void ProjectorBank::on_make_safe(Deadline deadline, Completion<> done) {
  each(0, &Projector::make_safe, deadline, true, {}, std::move(done));
}

void ProjectorBank::blank(Deadline deadline, Completion<> done) {
  if (members_.size() == 1) {
    members_.front().device->blank(deadline, std::move(done));
    return;
  }
  each(0, &Projector::blank, deadline, true, {}, std::move(done));
}

// Each member in turn: the projectors share nothing, but aligned one after the
// other they keep the log readable and the first failure first.
void ProjectorBank::check_alignment(Deadline deadline, Completion<AlignmentReport> done) {
  align_from(0, deadline, std::nullopt, std::move(done));
}

void ProjectorBank::align_from(std::size_t index, Deadline deadline, std::optional<AlignmentReport> reported,
                               Completion<AlignmentReport> done) {
  if (index == members_.size()) {
    done(*reported);
    return;
  }
  const Member& m = members_[index];
  m.device->check_alignment(deadline, [this, index, deadline, reported = std::move(reported),
                                       done = std::move(done)](Result<AlignmentReport> r) mutable {
    if (!r.ok()) {
      done(named(members_[index], r.error()));
      return;
    }
    AlignmentReport report = r.value();
    if (members_.size() > 1) report.projector = members_[index].name;
    const bool first_beyond = !report.within_limit && (!reported || reported->within_limit);
    const bool larger = reported && reported->within_limit && report.within_limit && report.residual_mm > reported->residual_mm;
    if (!reported || first_beyond || larger) reported = report;
    align_from(index + 1, deadline, std::move(reported), std::move(done));
  });
}

void ProjectorBank::project_point(const Eigen::Vector3d& point_in_part, Deadline deadline, Completion<> done) {
  if (members_.size() == 1) {
    members_.front().device->project_point(point_in_part, deadline, std::move(done));
    return;
  }
  done(Fault{FaultSource::Projector, FaultStatus::Refused,
             "a cell with several projectors draws each point with the one its plan names"});
}

void ProjectorBank::project_polylines(const std::vector<std::vector<Eigen::Vector3d>>& polylines_in_part,
                                      Deadline deadline, Completion<> done) {
  if (members_.size() == 1) {
    members_.front().device->project_polylines(polylines_in_part, deadline, std::move(done));
    return;
  }
  done(Fault{FaultSource::Projector, FaultStatus::Refused,
             "a cell with several projectors draws each outline with a projector that reaches it"});
}

void ProjectorBank::draw(std::vector<Figure> figures, Deadline deadline, Completion<> done) {
  for (const Figure& f : figures) {
    if (members_.size() > 1 && member(f.projector) == nullptr) {
      done(Fault{FaultSource::Projector, FaultStatus::Refused, "the cell has no projector named '" + f.projector + "'"});
      return;
    }
  }
  auto shared = std::make_shared<const std::vector<Figure>>(std::move(figures));
  each(0, &Projector::blank, deadline, false, {},
       [this, shared, deadline, done = std::move(done)](Result<> r) mutable {
         if (!r.ok()) {
           done(r.error());
           return;
         }
         draw_from(0, std::move(shared), deadline, std::move(done));
       });
}

void ProjectorBank::draw_from(std::size_t index, std::shared_ptr<const std::vector<Figure>> figures, Deadline deadline,
                              Completion<> done) {
  if (index == members_.size()) {
    done(Done{});
    return;
  }
  std::vector<std::vector<Eigen::Vector3d>> lines;
  for (const Figure& f : *figures) {
    if (members_.size() == 1 || f.projector == members_[index].name) lines.push_back(f.points_in_part);
  }
  if (lines.empty()) {
    draw_from(index + 1, std::move(figures), deadline, std::move(done));
    return;
  }
  members_[index].device->project_polylines(
      lines, deadline, [this, index, figures, deadline, done = std::move(done)](Result<> r) mutable {
        if (!r.ok()) {
          done(named(members_[index], r.error()));
          return;
        }
        draw_from(index + 1, std::move(figures), deadline, std::move(done));
      });
}

}  // namespace thermocell::drivers
