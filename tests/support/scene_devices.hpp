#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>

#include <atomic>
#include <cmath>
#include <mutex>
#include <numbers>
#include <optional>
#include <thread>
#include <vector>

#include "drivers/camera.hpp"
#include "drivers/lamps.hpp"
#include "drivers/projector.hpp"
#include "drivers/robot.hpp"
#include "sim/scene/thermal_scene.hpp"

// In-process devices around a thermal scene, for sequencer tests without any
// network: the robot stands where it is sent, the lamps follow their command
// exactly, the projector lights what it is told, and the camera renders the scene
// at the requested rate on its own thread. Faults are switches.
namespace thermocell::test {

class SceneDevices {
 public:
  SceneDevices(boost::asio::io_context& io, const Clock& clock) : io_(io), clock_(clock) {}
  ~SceneDevices() { camera.stop_thread(); }

  // What the scene reads.
  sim::SceneSources sources() {
    sim::SceneSources s;
    s.base_from_flange = [this](Clock::time_point) { return robot.pose(); };
    s.lamp_power_pct = [this](Clock::time_point t) { return lamps.power(t); };
    s.lit_marks = [this] { return projector.marks(); };
    return s;
  }
  void attach(sim::ThermalScene& scene) { camera.scene = &scene; }

  struct Base {
    explicit Base(SceneDevices& devices) : owner(devices) {}
    SceneDevices& owner;
    template <class T>
    void later(drivers::Completion<T> done, drivers::Result<T> r) {
      boost::asio::post(owner.io_, [done = std::move(done), r = std::move(r)]() mutable { done(std::move(r)); });
    }
  };

  struct FakeRobot final : drivers::Robot, Base {
    using Base::Base;
    std::string_view name() const override { return "robot"; }
    void on_configure(drivers::Deadline, drivers::Completion<> d) override { later<drivers::Done>(std::move(d), drivers::Done{}); }
    void on_make_safe(drivers::Deadline, drivers::Completion<> d) override { later<drivers::Done>(std::move(d), drivers::Done{}); }
    void move(const drivers::MoveCommand& c, drivers::Deadline, drivers::Completion<drivers::MoveDone> d) override {
      ++moves;
      {
        const std::lock_guard lock(mutex);
        pose_ = c.base_from_tool_target;
      }
      drivers::MoveDone m;
      m.base_from_tool_actual = c.base_from_tool_target;
      m.in_position_at = owner.clock_.now();
      later<drivers::MoveDone>(std::move(d), m);
    }
    void stop(drivers::Deadline, drivers::Completion<> d) override { later<drivers::Done>(std::move(d), drivers::Done{}); }
    std::optional<drivers::PoseSample> latest_pose() const override { return drivers::PoseSample{pose(), owner.clock_.now(), 0}; }
    void mark_standstill_reference() override {}
    drivers::StandstillReport standstill_report() const override {
      drivers::StandstillReport r;
      r.samples = 100;
      r.max_translation_mm = creep_mm;
      r.still = creep_mm < 0.05;
      return r;
    }
    Rigid3d pose() const {
      const std::lock_guard lock(mutex);
      return pose_;
    }
    mutable std::mutex mutex;
    Rigid3d pose_;
    std::atomic<int> moves{0};
    double creep_mm = 0;
  };

  struct FakeLamps final : drivers::Lamps, Base {
    using Base::Base;
    std::string_view name() const override { return "lamps"; }
    void on_configure(drivers::Deadline, drivers::Completion<> d) override { later<drivers::Done>(std::move(d), drivers::Done{}); }
    void on_make_safe(drivers::Deadline, drivers::Completion<> d) override {
      on = false;
      later<drivers::Done>(std::move(d), drivers::Done{});
    }
    void start(const drivers::ExcitationCommand& c, drivers::Deadline, drivers::Completion<drivers::ExcitationStarted> d) override {
      if (refuse_start) {
        later<drivers::ExcitationStarted>(std::move(d), Fault{FaultSource::Lamps, FaultStatus::DeviceFault, "over-temperature"});
        return;
      }
      const std::lock_guard lock(mutex);
      command = c;
      t0 = owner.clock_.now();
      on = true;
      ++starts;
      later<drivers::ExcitationStarted>(std::move(d), drivers::ExcitationStarted{t0});
    }
    void off(drivers::Deadline, drivers::Completion<drivers::LampReadback> d) override {
      on = false;
      ++offs;
      later<drivers::LampReadback>(std::move(d), drivers::LampReadback{});
    }
    drivers::LampReadback last_readback() const override { return {}; }
    std::optional<Fault> unconfirmed_off() const override { return std::nullopt; }
    double power(Clock::time_point t) const {
      const std::lock_guard lock(mutex);
      if (!on || t < t0 || dark) return 0;
      return command.offset_pct + command.amplitude_pct * std::cos(2 * std::numbers::pi * command.frequency_hz * to_seconds(t - t0));
    }
    mutable std::mutex mutex;
    drivers::ExcitationCommand command;
    Clock::time_point t0;
    std::atomic<bool> on{false};
    std::atomic<int> starts{0}, offs{0};
    bool refuse_start = false;
    // A power stage that does not follow (a tripped breaker, or the device's own
    // watchdog having switched off): every command is acknowledged, no light comes.
    bool dark = false;
  };

  struct FakeProjector final : drivers::Projector, Base {
    using Base::Base;
    std::string_view name() const override { return "projector"; }
    void on_configure(drivers::Deadline, drivers::Completion<> d) override { later<drivers::Done>(std::move(d), drivers::Done{}); }
    void on_deactivate(drivers::Deadline, drivers::Completion<> d) override { blank({}, std::move(d)); }
    void on_make_safe(drivers::Deadline, drivers::Completion<> d) override { blank({}, std::move(d)); }
    void check_alignment(drivers::Deadline, drivers::Completion<drivers::AlignmentReport> d) override {
      later<drivers::AlignmentReport>(std::move(d), drivers::AlignmentReport{0.2, true, {}});
    }
    void project_point(const Eigen::Vector3d& p, drivers::Deadline, drivers::Completion<> d) override {
      {
        const std::lock_guard lock(mutex);
        lit = {{p, 2.0}};
      }
      later<drivers::Done>(std::move(d), drivers::Done{});
    }
    void project_polylines(const std::vector<std::vector<Eigen::Vector3d>>&, drivers::Deadline,
                           drivers::Completion<> d) override {
      later<drivers::Done>(std::move(d), drivers::Done{});
    }
    void blank(drivers::Deadline, drivers::Completion<> d) override {
      {
        const std::lock_guard lock(mutex);
        lit.clear();
      }
      ++blanks;
      later<drivers::Done>(std::move(d), drivers::Done{});
    }
    std::vector<sim::LitMark> marks() const {
      const std::lock_guard lock(mutex);
      return lit;
    }
    mutable std::mutex mutex;
    std::vector<sim::LitMark> lit;
    std::atomic<int> blanks{0};
  };

  struct FakeCamera final : drivers::Camera, Base {
    using Base::Base;
    std::string_view name() const override { return "camera"; }
    void on_configure(drivers::Deadline, drivers::Completion<> d) override { later<drivers::Done>(std::move(d), drivers::Done{}); }
    void on_make_safe(drivers::Deadline, drivers::Completion<> d) override {
      stop_thread();
      later<drivers::Done>(std::move(d), drivers::Done{});
    }
    void start_stream(const drivers::StreamRequest& r, drivers::FrameSink& sink, drivers::Deadline, drivers::Completion<> d) override {
      stop_thread();
      streaming = true;
      const Clock::duration period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1 / r.frame_rate_hz));
      thread = std::thread([this, &sink, period] {
        std::vector<std::uint16_t> pixels(static_cast<std::size_t>(scene->width()) * scene->height());
        std::uint64_t id = 1;
        Clock::time_point next = owner.clock_.now();
        while (streaming) {
          owner.clock_.sleep_until(next);
          if (!streaming) break;
          if (lose_frame_at != 0 && id == lose_frame_at) {
            sink.on_frame_lost(id, id + 1);
            ++id;
          }
          // Exposed on the camera's own regular schedule, however long a render took.
          const Clock::time_point t = next;
          scene->render(t, pixels.data(), scene->width(), scene->height(), static_cast<std::size_t>(scene->width()));
          drivers::FrameView f{pixels.data(), scene->width(), scene->height(), static_cast<std::size_t>(scene->width()), id++, 0, t};
          sink.on_frame(f);
          ++frames;
          next += period;
        }
      });
      later<drivers::Done>(std::move(d), drivers::Done{});
    }
    void stop_stream(drivers::Deadline, drivers::Completion<drivers::StreamStats> d) override {
      stop_thread();
      drivers::StreamStats s;
      s.frames = frames;
      later<drivers::StreamStats>(std::move(d), s);
    }
    void grab_average(int n, drivers::Deadline, drivers::Completion<drivers::AveragedFrame> d) override {
      drivers::AveragedFrame f;
      f.width = scene->width();
      f.height = scene->height();
      f.pixels.assign(static_cast<std::size_t>(f.width) * f.height, 0.f);
      std::vector<std::uint16_t> pixels(f.pixels.size());
      for (int k = 0; k < n; ++k) {
        scene->render(owner.clock_.now(), pixels.data(), f.width, f.height, static_cast<std::size_t>(f.width));
        for (std::size_t i = 0; i < pixels.size(); ++i) f.pixels[i] += static_cast<float>(pixels[i]) / static_cast<float>(n);
      }
      f.frames = n;
      later<drivers::AveragedFrame>(std::move(d), std::move(f));
    }
    void stop_thread() {
      streaming = false;
      if (thread.joinable()) thread.join();
    }
    sim::ThermalScene* scene = nullptr;
    std::thread thread;
    std::atomic<bool> streaming{false};
    std::atomic<std::uint64_t> frames{0};
    std::uint64_t lose_frame_at = 0;
  };

  boost::asio::io_context& io_;
  const Clock& clock_;
  FakeRobot robot{*this};
  FakeLamps lamps{*this};
  FakeProjector projector{*this};
  FakeCamera camera{*this};
};

}  // namespace thermocell::test
