#pragma once

#include <boost/asio/basic_waitable_timer.hpp>

#include "core/clock.hpp"

namespace thermocell {

// Asio's timers need a clock type with a static now(), so an injected Clock
// instance cannot be handed to a timer directly. The composition root binds one
// Clock for the process (ClockBinding); AsioClock reads it, and the wait traits
// turn the remaining clock time into the real time the reactor sleeps. Unbound,
// AsioClock is the steady clock.
struct AsioClock {
  using rep = Clock::rep;
  using period = Clock::period;
  using duration = Clock::duration;
  using time_point = Clock::time_point;
  static constexpr bool is_steady = true;
  static time_point now() noexcept;
};

struct AsioClockWaitTraits {
  static AsioClock::duration to_wait_duration(const AsioClock::duration& d);
  static AsioClock::duration to_wait_duration(const AsioClock::time_point& t);
};

using AsioTimer = boost::asio::basic_waitable_timer<AsioClock, AsioClockWaitTraits>;

// Binds `clock` to AsioClock for its lifetime. Only one binding may exist at a time;
// a second one throws, since two clocks in one process would make timestamps disagree.
class ClockBinding {
 public:
  explicit ClockBinding(const Clock& clock);
  ~ClockBinding();
  ClockBinding(const ClockBinding&) = delete;
  ClockBinding& operator=(const ClockBinding&) = delete;
};

// The clock AsioClock reads now: the bound one, or the steady clock.
const Clock& bound_clock();

}  // namespace thermocell
