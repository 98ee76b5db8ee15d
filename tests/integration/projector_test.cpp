// The projector driver against the projector simulator on loopback, and the
// simulated world seeing what the projector lights.
#include <catch2/catch.hpp>

#include <opencv2/core.hpp>

#include <atomic>
#include <chrono>
#include <optional>
#include <string>
#include <thread>

#include "config/load.hpp"
#include "drivers/projector/lap_projector.hpp"
#include "drivers/projector/projector_bank.hpp"
#include "reconstruction/spots/spots.hpp"
#include "sim/projector/projector_simulator.hpp"
#include "sim/scene/thermal_scene.hpp"
#include "tests/support/event_loop.hpp"
#include "tests/support/eventually.hpp"
#include "tests/support/field_render.hpp"
#include "tests/support/plate_scene.hpp"
#include "tests/support/temp_dir.hpp"

using namespace std::chrono_literals;
using namespace thermocell;
using drivers::Done;

using test::eventually;

namespace {

config::ProjectorConfig projector_config(const std::string& name, std::uint16_t port) {
  config::ProjectorConfig c;
  c.name = name;
  c.endpoint = {"127.0.0.1", port};
  c.timeout_ms = 500;
  c.max_alignment_residual_mm = 0.4;
  c.mark_size_mm = 2;
  c.position_mm = {0, 0, 3000};  // above the part, aimed at its origin
  c.aim_mm = {0, 0, 0};
  c.dialect_file = test::source_dir() / "config/projectors/lap-default.yaml";
  c.dialect = config::load_projector_dialect(c.dialect_file);
  return c;
}

struct ProjectorCell {
  explicit ProjectorCell(double residual_mm = 0.2) : simulator("127.0.0.1", 0, residual_mm) {
    simulator.start();
    projector.emplace(loop.io(), projector_config("projector", simulator.port()), clock);
    projector->set_fault_handler([this](const Fault&) { faults.fetch_add(1); });
  }
  ~ProjectorCell() { loop.stop(); }
  drivers::Result<Done> call(const std::function<void(drivers::Completion<>)>& f) { return loop.call<Done>(f); }
  drivers::Deadline soon() const { return clock.now() + 2s; }
  void bring_up() {
    REQUIRE(call([&](auto done) { projector->configure(soon(), done); }).ok());
    REQUIRE(call([&](auto done) { projector->activate(soon(), done); }).ok());
  }
  drivers::Result<drivers::AlignmentReport> align() {
    return loop.call<drivers::AlignmentReport>([&](auto done) { projector->check_alignment(soon(), done); });
  }
  drivers::Result<Done> point(const Eigen::Vector3d& p) {
    return call([&](auto done) { projector->project_point(p, soon(), done); });
  }

  SteadyClock clock;
  sim::ProjectorSimulator simulator;
  test::EventLoop loop;
  std::optional<drivers::LapProjector> projector;
  std::atomic<int> faults{0};
};

// Two projectors on one loop as the cell runtime has them: a bank over two drivers,
// each with its own simulator.
struct ProjectorPair {
  explicit ProjectorPair(double right_residual_mm = 0.2) : left_sim("127.0.0.1", 0, 0.15), right_sim("127.0.0.1", 0, right_residual_mm) {
    left_sim.start();
    right_sim.start();
    left.emplace(loop.io(), projector_config("left", left_sim.port()), clock);
    right.emplace(loop.io(), projector_config("right", right_sim.port()), clock);
    bank.emplace(std::vector<drivers::ProjectorBank::Member>{{"left", &*left}, {"right", &*right}});
    bank->set_fault_handler([this](const Fault& f) { faults.push_back(f.to_string()); });
  }
  ~ProjectorPair() { loop.stop(); }
  drivers::Result<Done> call(const std::function<void(drivers::Completion<>)>& f) { return loop.call<Done>(f); }
  drivers::Deadline soon() const { return clock.now() + 2s; }
  drivers::Result<drivers::AlignmentReport> reset() {
    if (!call([&](auto done) { bank->configure(soon(), done); }).ok()) return Fault{FaultSource::Projector, FaultStatus::Refused, "configure"};
    if (!call([&](auto done) { bank->activate(soon(), done); }).ok()) return Fault{FaultSource::Projector, FaultStatus::Refused, "activate"};
    return loop.call<drivers::AlignmentReport>([&](auto done) { bank->check_alignment(soon(), done); });
  }

  SteadyClock clock;
  sim::ProjectorSimulator left_sim, right_sim;
  test::EventLoop loop;
  std::optional<drivers::LapProjector> left, right;
  std::optional<drivers::ProjectorBank> bank;
  std::vector<std::string> faults;  // on the loop's thread; read after it stopped or between calls
};

}  // namespace

TEST_CASE("Projector bank: every projector aligned, points drawn by the one named, all blanked", "[projector]") {
  ProjectorPair cell;
  const auto report = cell.reset();
  REQUIRE(report.ok());
  CHECK(report.value().within_limit);
  // The larger residual of the two, named.
  CHECK(report.value().residual_mm == Approx(0.2));
  CHECK(report.value().projector == "right");
  // Each simulator was asked for its alignment: each driver now projects.
  drivers::Projector* right = cell.loop.get([&] { return cell.bank->member("right"); });
  REQUIRE(right == &*cell.right);
  CHECK(cell.loop.get([&] { return cell.bank->member("middle"); }) == nullptr);
  REQUIRE(cell.call([&](auto done) { right->project_point({40, 5, 0}, cell.soon(), done); }).ok());
  CHECK(cell.left_sim.lit_marks().empty());
  REQUIRE(cell.right_sim.lit_marks().size() == 1);
  CHECK(cell.right_sim.lit_marks()[0].point_in_part.x() == Approx(40));
  // Which point is the plan's to say: the bank itself does not pick.
  const auto unnamed = cell.call([&](auto done) { cell.bank->project_point({0, 0, 0}, cell.soon(), done); });
  REQUIRE_FALSE(unnamed.ok());
  CHECK_THAT(unnamed.error().detail, Catch::Contains("the one its plan names"));

  // Figures, each to its projector, after both are blanked.
  std::vector<drivers::ProjectorBank::Figure> figures{{"left", {{-50, 0, 0}, {-40, 0, 0}, {-40, 10, 0}, {-50, 0, 0}}},
                                                      {"right", {{50, 0, 0}, {60, 0, 0}, {50, 0, 0}}}};
  REQUIRE(cell.call([&](auto done) { cell.bank->draw(figures, cell.soon(), done); }).ok());
  CHECK(cell.right_sim.lit_marks().empty());
  REQUIRE(cell.left_sim.lit_polylines().size() == 1);
  CHECK(cell.left_sim.lit_polylines()[0].points_in_part.size() == 4);
  REQUIRE(cell.right_sim.lit_polylines().size() == 1);
  CHECK(cell.right_sim.lit_polylines()[0].points_in_part.front().x() == Approx(50));
  const auto unknown = cell.call([&](auto done) { cell.bank->draw({{"middle", {{0, 0, 0}, {1, 0, 0}}}}, cell.soon(), done); });
  REQUIRE_FALSE(unknown.ok());
  CHECK_THAT(unknown.error().detail, Catch::Contains("no projector named 'middle'"));
  CHECK(cell.left_sim.lit_polylines().size() == 1);  // refused before anything was blanked

  // Safe: both dark, as each simulator sees it.
  REQUIRE(cell.call([&](auto done) { cell.bank->make_safe(cell.soon(), done); }).ok());
  CHECK(cell.left_sim.lit_polylines().empty());
  CHECK(cell.right_sim.lit_polylines().empty());
  CHECK(cell.left_sim.lit_marks().empty());
}

TEST_CASE("Projector bank: one projector beyond its limit fails the alignment, named, and a dropped one is the bank fault", "[projector]") {
  ProjectorPair cell(0.55);
  const auto report = cell.reset();
  REQUIRE(report.ok());
  CHECK_FALSE(report.value().within_limit);
  CHECK(report.value().projector == "right");
  CHECK(report.value().residual_mm == Approx(0.55));
  // The left one is aligned and draws; the right one refuses.
  REQUIRE(cell.call([&](auto done) { cell.left->project_point({-40, 0, 0}, cell.soon(), done); }).ok());
  CHECK_FALSE(cell.call([&](auto done) { cell.right->project_point({40, 0, 0}, cell.soon(), done); }).ok());

  cell.left_sim.drop_client();
  REQUIRE(eventually([&] { return cell.left_sim.lit_marks().empty(); }));
  CHECK_FALSE(cell.call([&](auto done) { cell.left->project_point({-41, 0, 0}, cell.soon(), done); }).ok());
  REQUIRE(eventually([&] { return cell.loop.get([&] { return cell.faults.size(); }) >= 1u; }));
  const std::string first = cell.loop.get([&] { return cell.faults.front(); });
  CHECK_THAT(first, Catch::Contains("projector 'left': "));
  CHECK(cell.loop.get([&] { return cell.bank->state(); }) == drivers::LifecycleState::Error);
}

TEST_CASE("Projector: aligned, a point and an outline lit, blanked", "[projector]") {
  ProjectorCell cell;
  cell.bring_up();
  CHECK_THAT(cell.projector->version(), Catch::Contains("projector simulator"));
  // Not yet checked: refused.
  const auto early = cell.point({10, 20, 0});
  REQUIRE_FALSE(early.ok());
  CHECK(early.error().status == FaultStatus::Refused);
  const auto report = cell.align();
  REQUIRE(report.ok());
  CHECK(report.value().residual_mm == Approx(0.2));
  CHECK(report.value().within_limit);
  REQUIRE(cell.point({10.25, -20.5, 0.125}).ok());
  auto lit = cell.simulator.lit_marks();
  REQUIRE(lit.size() == 1);
  CHECK(lit[0].point_in_part.x() == Approx(10.25));
  CHECK(lit[0].point_in_part.z() == Approx(0.125));
  CHECK(lit[0].size_mm == Approx(2));
  REQUIRE(cell.call([&](auto done) {
                  cell.projector->project_polylines({{{0, 0, 0}, {10, 0, 0}, {10, 10, 0}, {0, 10, 0}}}, cell.soon(), done);
                }).ok());
  REQUIRE(cell.simulator.lit_polylines().size() == 1);
  CHECK(cell.simulator.lit_polylines()[0].points_in_part.size() == 4);
  REQUIRE(cell.call([&](auto done) { cell.projector->blank(cell.soon(), done); }).ok());
  CHECK(cell.simulator.lit_marks().empty());
  CHECK(cell.simulator.lit_polylines().empty());
  // Deactivating blanks too.
  REQUIRE(cell.point({1, 2, 3}).ok());
  REQUIRE(cell.call([&](auto done) { cell.projector->deactivate(cell.soon(), done); }).ok());
  CHECK(cell.simulator.lit_marks().empty());
  CHECK(cell.simulator.status().errors == 0);
}

TEST_CASE("Projector: refuses to project above the alignment limit", "[projector]") {
  ProjectorCell cell(0.55);
  cell.bring_up();
  const auto report = cell.align();
  REQUIRE(report.ok());
  CHECK_FALSE(report.value().within_limit);
  const auto r = cell.point({0, 0, 0});
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::Refused);
  CHECK_THAT(r.error().detail, Catch::Contains("above the limit"));
  CHECK(cell.simulator.lit_marks().empty());
  // Realigned: allowed again after a new check.
  cell.simulator.set_alignment_residual(0.15);
  REQUIRE(cell.align().value().within_limit);
  CHECK(cell.point({0, 0, 0}).ok());
}

TEST_CASE("Projector: a dropped link blanks the projector, is a fault, and comes back blank", "[projector]") {
  ProjectorCell cell;
  cell.bring_up();
  REQUIRE(cell.align().ok());
  REQUIRE(cell.point({5, 5, 0}).ok());
  REQUIRE(cell.simulator.lit_marks().size() == 1);
  cell.simulator.drop_client();
  // The simulator blanks on disconnect; the driver notices at its next command or read.
  REQUIRE(eventually([&] { return cell.simulator.lit_marks().empty(); }));
  const auto r = cell.point({6, 6, 0});
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().status == FaultStatus::Disconnected);
  CHECK(cell.faults >= 1);
  // Reconnected by itself, blank, and the alignment must be checked again.
  REQUIRE(eventually([&] { return cell.loop.get([&] { return cell.projector->statistics(); }).reconnects == 1; }));
  REQUIRE(cell.call([&](auto done) { cell.projector->activate(cell.soon(), done); }).ok());
  const auto unchecked = cell.point({6, 6, 0});
  REQUIRE_FALSE(unchecked.ok());
  CHECK_THAT(unchecked.error().detail, Catch::Contains("not checked"));
  CHECK(cell.simulator.status().connections == 2);
}

TEST_CASE("Projector: a lit point is a laser spot where it projects through the true pose", "[projector][scene]") {
  ProjectorCell cell;
  cell.bring_up();
  REQUIRE(cell.align().ok());
  const Eigen::Vector3d point(-12.5, 18.75, 0);
  REQUIRE(cell.point(point).ok());
  sim::SceneSources sources;
  sources.lit_marks = [&] { return cell.simulator.lit_marks(); };
  sim::ThermalScene scene(test::plate_scene(), Rigid3d(), sources, cell.clock);
  scene.set_fixed_camera(test::camera_above(Eigen::Vector3d(0, 0, 0), 550));
  cv::Mat frame(scene.height(), scene.width(), CV_16UC1);
  scene.render(cell.clock.now(), frame.ptr<std::uint16_t>(), scene.width(), scene.height(), static_cast<std::size_t>(scene.width()));
  const auto truth = scene.true_pixel_of(point, cell.clock.now());
  REQUIRE(truth);
  const SpotDetection found = test::detect_near(frame, *truth);
  REQUIRE(found.found);
  CHECK((found.spot.pixel - *truth).norm() < 0.2);
  // Blanked: no spot left.
  REQUIRE(cell.call([&](auto done) { cell.projector->blank(cell.soon(), done); }).ok());
  scene.render(cell.clock.now(), frame.ptr<std::uint16_t>(), scene.width(), scene.height(), static_cast<std::size_t>(scene.width()));
  CHECK_FALSE(test::detect_near(frame, *truth).found);
}
