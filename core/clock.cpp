#include "core/clock.hpp"

#include <stdexcept>
#include <string>
#include <thread>

namespace thermocell {

Clock::time_point SteadyClock::now() const {
  return time_point(std::chrono::duration_cast<duration>(
      std::chrono::steady_clock::now().time_since_epoch()));
}

void SteadyClock::sleep_until(time_point t) const {
  std::this_thread::sleep_until(std::chrono::steady_clock::time_point(
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(t.time_since_epoch())));
}

ScaledClock::ScaledClock(double scale, time_point start)
    : scale_(scale), start_(start), real_start_(std::chrono::steady_clock::now()) {
  if (!(scale > 0)) throw std::invalid_argument("ScaledClock: scale must be > 0, got " + std::to_string(scale));
}

Clock::time_point ScaledClock::now() const {
  const auto real = std::chrono::steady_clock::now() - real_start_;
  return start_ + std::chrono::duration_cast<duration>(
                      std::chrono::duration<double, std::nano>(static_cast<double>(real.count()) * scale_));
}

std::chrono::nanoseconds ScaledClock::real_wait(duration d) const {
  return std::chrono::nanoseconds(static_cast<std::int64_t>(static_cast<double>(d.count()) / scale_));
}

void ScaledClock::sleep_until(time_point t) const {
  // Rounding in real_wait may wake us a few nanoseconds early; loop until the
  // clock itself says the deadline has passed.
  for (auto remaining = t - now(); remaining > duration::zero(); remaining = t - now()) {
    std::this_thread::sleep_for(real_wait(remaining) + std::chrono::nanoseconds(1));
  }
}

ManualClock::ManualClock(time_point start) : now_ns_(start.time_since_epoch().count()) {}

Clock::time_point ManualClock::now() const { return time_point(duration(now_ns_.load())); }

std::chrono::nanoseconds ManualClock::real_wait(duration d) const {
  if (d <= duration::zero()) return duration::zero();
  return std::min<duration>(d, kManualPoll);
}

void ManualClock::sleep_until(time_point t) const {
  std::unique_lock lock(mutex_);
  advanced_.wait(lock, [&] { return now() >= t; });
}

void ManualClock::advance(duration d) {
  if (d < duration::zero()) throw std::invalid_argument("ManualClock::advance: negative step");
  {
    std::lock_guard lock(mutex_);
    now_ns_.fetch_add(d.count());
  }
  advanced_.notify_all();
}

void ManualClock::set(time_point t) {
  {
    std::lock_guard lock(mutex_);
    if (t < now()) throw std::invalid_argument("ManualClock::set: time may not go backwards");
    now_ns_.store(t.time_since_epoch().count());
  }
  advanced_.notify_all();
}

double to_seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
double to_seconds(Clock::time_point t) { return to_seconds(t.time_since_epoch()); }

}  // namespace thermocell
