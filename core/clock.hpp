#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace thermocell {

// The time every component reads, injected by reference. Production runs on the
// steady clock; dry runs use a scaled clock so that real lock-in periods pass in
// seconds with every timestamp still consistent; tests step a manual clock.
class Clock {
 public:
  using rep = std::int64_t;
  using period = std::nano;
  using duration = std::chrono::nanoseconds;
  using time_point = std::chrono::time_point<Clock, duration>;
  static constexpr bool is_steady = true;

  virtual ~Clock() = default;
  virtual time_point now() const = 0;
  // How long a thread must really wait for this clock to advance by `d`.
  virtual std::chrono::nanoseconds real_wait(duration d) const = 0;
  // Blocks the calling thread until now() >= t. For threads outside the Asio loop
  // (simulators); the event loop uses AsioTimer instead.
  virtual void sleep_until(time_point t) const = 0;
};

class SteadyClock final : public Clock {
 public:
  time_point now() const override;
  std::chrono::nanoseconds real_wait(duration d) const override { return d; }
  void sleep_until(time_point t) const override;
};

// Runs `scale` times faster than real time, starting at `start` when constructed.
class ScaledClock final : public Clock {
 public:
  explicit ScaledClock(double scale, time_point start = time_point{});
  double scale() const { return scale_; }
  time_point now() const override;
  std::chrono::nanoseconds real_wait(duration d) const override;
  void sleep_until(time_point t) const override;

 private:
  double scale_;
  time_point start_;
  std::chrono::steady_clock::time_point real_start_;
};

// Moves only when told. Threads in sleep_until() wake when advance() passes their
// deadline; Asio timers see the new time within kManualPoll of real time.
class ManualClock final : public Clock {
 public:
  static constexpr std::chrono::milliseconds kManualPoll{1};

  explicit ManualClock(time_point start = time_point{});
  time_point now() const override;
  std::chrono::nanoseconds real_wait(duration d) const override;
  void sleep_until(time_point t) const override;

  void advance(duration d);
  void set(time_point t);  // never backwards: a steady clock must not go back

 private:
  std::atomic<std::int64_t> now_ns_;
  mutable std::mutex mutex_;
  mutable std::condition_variable advanced_;
};

// Seconds as double, for logs, journals and lock-in timestamps.
double to_seconds(Clock::duration d);
double to_seconds(Clock::time_point t);

}  // namespace thermocell
