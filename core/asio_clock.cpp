#include "core/asio_clock.hpp"

#include <atomic>

#include "core/error.hpp"

namespace thermocell {
namespace {

const SteadyClock kSteady;
std::atomic<const Clock*> g_bound{nullptr};

}  // namespace

const Clock& bound_clock() {
  const Clock* clock = g_bound.load(std::memory_order_acquire);
  return clock != nullptr ? *clock : kSteady;
}

AsioClock::time_point AsioClock::now() noexcept { return bound_clock().now(); }

AsioClock::duration AsioClockWaitTraits::to_wait_duration(const AsioClock::duration& d) {
  return bound_clock().real_wait(d);
}

AsioClock::duration AsioClockWaitTraits::to_wait_duration(const AsioClock::time_point& t) {
  return bound_clock().real_wait(t - AsioClock::now());
}

ClockBinding::ClockBinding(const Clock& clock) {
  const Clock* expected = nullptr;
  if (!g_bound.compare_exchange_strong(expected, &clock, std::memory_order_acq_rel)) {
    throw Error("ClockBinding: a clock is already bound to the Asio timers of this process");
  }
}

ClockBinding::~ClockBinding() { g_bound.store(nullptr, std::memory_order_release); }

}  // namespace thermocell
