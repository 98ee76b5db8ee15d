#pragma once

#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "drivers/camera.hpp"
#include "drivers/lamps.hpp"
#include "drivers/projector.hpp"
#include "drivers/robot.hpp"
#include "sequencer/field_runner.hpp"

// Devices that do nothing by themselves: every call is written to one shared log
// ("lamps.off", "camera.start_stream", ...) and its completion is held until the
// test completes or fails it. With a ManualClock and an event loop nobody runs,
// a test drives a state machine one event at a time, without threads.
namespace thermocell::test {

class ScriptedDevices {
 public:
  std::vector<std::string> log;

  template <class T>
  struct Pending {
    drivers::Completion<T> done;
    explicit operator bool() const { return static_cast<bool>(done); }
    void complete(T value = T{}) { std::exchange(done, nullptr)(std::move(value)); }
    void fail(Fault fault) { std::exchange(done, nullptr)(std::move(fault)); }
  };

  struct Base {
    Base(ScriptedDevices& devices, const char* name) : owner(devices), name_(name) {}
    ScriptedDevices& owner;
    const char* name_;
    template <class T>
    void hold(const char* op, Pending<T>& slot, drivers::Completion<T> done) {
      owner.log.push_back(std::string(name_) + "." + op);
      slot.done = std::move(done);
    }
    std::string_view name() const { return name_; }
  };

  // The lifecycle is not what these tests drive: it completes at once.
  template <class Interface>
  struct Device : Interface, Base {
    using Base::Base;
    std::string_view name() const override { return Base::name(); }

   protected:
    void on_configure(drivers::Deadline, drivers::Completion<> d) override { d(drivers::Done{}); }
    void on_make_safe(drivers::Deadline, drivers::Completion<> d) override {
      owner.log.push_back(std::string(name_) + ".make_safe");
      if (hold_make_safe) {
        made_safe.done = std::move(d);
      } else {
        d(drivers::Done{});
      }
    }

   public:
    bool hold_make_safe = false;  // then the test answers made_safe
    Pending<drivers::Done> made_safe;
  };

  struct Robot final : Device<drivers::Robot> {
    explicit Robot(ScriptedDevices& d) : Device(d, "robot") {}
    void move(const drivers::MoveCommand& c, drivers::Deadline, drivers::Completion<drivers::MoveDone> d) override {
      target = c.base_from_tool_target;
      hold("move", moved, std::move(d));
    }
    void stop(drivers::Deadline, drivers::Completion<> d) override { hold("stop", stopped, std::move(d)); }
    std::optional<drivers::PoseSample> latest_pose() const override { return std::nullopt; }
    void mark_standstill_reference() override { owner.log.push_back("robot.mark_standstill_reference"); }
    drivers::StandstillReport standstill_report() const override {
      return drivers::StandstillReport{creep_mm < 0.05, creep_mm, 0, 100};
    }
    Rigid3d target;
    double creep_mm = 0;
    Pending<drivers::MoveDone> moved;
    Pending<drivers::Done> stopped;
  };

  struct Lamps final : Device<drivers::Lamps> {
    explicit Lamps(ScriptedDevices& d) : Device(d, "lamps") {}
    void start(const drivers::ExcitationCommand&, drivers::Deadline, drivers::Completion<drivers::ExcitationStarted> d) override {
      hold("start", started, std::move(d));
    }
    void off(drivers::Deadline, drivers::Completion<drivers::LampReadback> d) override { hold("off", offed, std::move(d)); }
    drivers::LampReadback last_readback() const override { return {}; }
    std::optional<Fault> unconfirmed_off() const override { return std::nullopt; }
    Pending<drivers::ExcitationStarted> started;
    Pending<drivers::LampReadback> offed;
  };

  struct Projector final : Device<drivers::Projector> {
    explicit Projector(ScriptedDevices& d) : Device(d, "projector") {}
    void check_alignment(drivers::Deadline, drivers::Completion<drivers::AlignmentReport> d) override {
      d(drivers::AlignmentReport{0.1, true, {}});
    }
    void project_point(const Eigen::Vector3d&, drivers::Deadline, drivers::Completion<> d) override {
      hold("project_point", answered, std::move(d));
    }
    void project_polylines(const std::vector<std::vector<Eigen::Vector3d>>&, drivers::Deadline,
                           drivers::Completion<> d) override {
      hold("project_polylines", answered, std::move(d));
    }
    void blank(drivers::Deadline, drivers::Completion<> d) override { hold("blank", answered, std::move(d)); }
    Pending<drivers::Done> answered;
  };

  struct Camera final : Device<drivers::Camera> {
    explicit Camera(ScriptedDevices& d) : Device(d, "camera") {}
    void start_stream(const drivers::StreamRequest& r, drivers::FrameSink& s, drivers::Deadline, drivers::Completion<> d) override {
      sink = &s;
      rate_hz = r.frame_rate_hz;
      hold("start_stream", started, std::move(d));
    }
    void stop_stream(drivers::Deadline, drivers::Completion<drivers::StreamStats> d) override {
      hold("stop_stream", stopped, std::move(d));
    }
    void grab_average(int, drivers::Deadline, drivers::Completion<drivers::AveragedFrame> d) override {
      hold("grab_average", grabbed, std::move(d));
    }
    drivers::FrameSink* sink = nullptr;
    double rate_hz = 0;
    Pending<drivers::Done> started;
    Pending<drivers::StreamStats> stopped;
    Pending<drivers::AveragedFrame> grabbed;
  };

  struct Recorder final : sequencer::JobRecorder {
    explicit Recorder(ScriptedDevices& d) : owner(d) {}
    std::set<int> completed_fields() override { return done_fields; }
    void event(const sequencer::JobEvent& e) override {
      const std::string name(to_string(e.kind));
      events.push_back(name);
      owner.log.push_back("recorder." + name);
    }
    void persist(const sequencer::FieldResult& field, drivers::Completion<> d) override {
      owner.log.push_back("recorder.persist");
      persisted_field = field.field_id;
      persisted.done = std::move(d);
    }
    void finish(drivers::Completion<> d) override { d(drivers::Done{}); }
    ScriptedDevices& owner;
    std::set<int> done_fields;
    std::vector<std::string> events;
    int persisted_field = 0;
    Pending<drivers::Done> persisted;
  };

  Robot robot{*this};
  Lamps lamps{*this};
  Projector projector{*this};
  Camera camera{*this};
  Recorder recorder{*this};

  sequencer::FieldRunner::Devices devices() { return {robot, lamps, projector, camera}; }
};

}  // namespace thermocell::test
