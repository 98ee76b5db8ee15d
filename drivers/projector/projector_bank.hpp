#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "drivers/projector.hpp"

// The cell's laser projectors as one device (the thesis' fuselage needed two to
// reach the whole part). The sequencer brings the
// bank up, checks its alignment and makes it safe as it did one projector: each
// step runs on every member in the cell's order, and Reset succeeds only when every
// member is aligned within its limit. Reference points go to the member the plan
// names (member()); blank() darkens them all. A fault of a member is the bank's,
// with the member's name in front.
namespace thermocell::drivers {

class ProjectorBank final : public Projector {
 public:
  struct Member {
    std::string name;
    Projector* device = nullptr;  // owned by the cell runtime, outlives the bank
  };
  explicit ProjectorBank(std::vector<Member> members);

  std::string_view name() const override { return "projector"; }
  const std::vector<Member>& members() const { return members_; }

  // Every member in turn; the report is the first member beyond its limit, or the
  // one with the largest residual, named.
  void check_alignment(Deadline deadline, Completion<AlignmentReport> done) override;
  // A bank of one passes these to its member; a larger bank refuses them, since
  // which member reaches the point is the plan's to say (member()).
  void project_point(const Eigen::Vector3d& point_in_part, Deadline deadline, Completion<> done) override;
  void project_polylines(const std::vector<std::vector<Eigen::Vector3d>>& polylines_in_part, Deadline deadline,
                         Completion<> done) override;
  void blank(Deadline deadline, Completion<> done) override;
  // By name; a bank of one answers its member to any name (a plan written for a
  // one-projector cell names none).
  Projector* member(std::string_view name) override;

  // Figures each drawn by the member named: every member blanked first, then each
  // member's figures in one go (LapProjector::project_polylines). An unknown name
  // is refused before anything is blanked.
  struct Figure {
    std::string projector;
    std::vector<Eigen::Vector3d> points_in_part;
  };
  void draw(std::vector<Figure> figures, Deadline deadline, Completion<> done);

 protected:
  void on_configure(Deadline deadline, Completion<> done) override;
  void on_activate(Deadline deadline, Completion<> done) override;
  void on_deactivate(Deadline deadline, Completion<> done) override;
  void on_make_safe(Deadline deadline, Completion<> done) override;

 private:
  using Step = void (Projector::*)(Deadline deadline, Completion<> done);  // configure, blank, ...
  // Runs `step` on every member from `index` on. Stops at the first failure, or
  // with `keep_going` runs on and reports the failure (one, as it was; several,
  // joined).
  void each(std::size_t index, Step step, Deadline deadline, bool keep_going, std::vector<Fault> failures,
            Completion<> done);
  void draw_from(std::size_t index, std::shared_ptr<const std::vector<Figure>> figures, Deadline deadline,
                 Completion<> done);
  void align_from(std::size_t index, Deadline deadline, std::optional<AlignmentReport> reported,
                  Completion<AlignmentReport> done);
  Fault named(const Member& m, Fault fault) const;

  std::vector<Member> members_;
};

}  // namespace thermocell::drivers
