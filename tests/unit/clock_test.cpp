#include <catch2/catch.hpp>

#include <boost/asio/io_context.hpp>
#include <thread>

#include "core/asio_clock.hpp"
#include "core/clock.hpp"
#include "core/error.hpp"

using namespace std::chrono_literals;
using thermocell::Clock;
using thermocell::ManualClock;
using thermocell::ScaledClock;

TEST_CASE("ManualClock moves only when told, never backwards", "[clock]") {
  ManualClock clock(Clock::time_point(5s));
  CHECK(clock.now() == Clock::time_point(5s));
  clock.advance(250ms);
  CHECK(clock.now() == Clock::time_point(5250ms));
  CHECK_THROWS_AS(clock.set(Clock::time_point(1s)), std::invalid_argument);
  CHECK_THROWS_AS(clock.advance(-1ms), std::invalid_argument);
  clock.set(Clock::time_point(10s));
  CHECK(thermocell::to_seconds(clock.now()) == 10.0);
}

TEST_CASE("ManualClock wakes a sleeping thread when time passes its deadline", "[clock]") {
  ManualClock clock;
  std::atomic<bool> woke{false};
  std::thread sleeper([&] {
    clock.sleep_until(Clock::time_point(3s));
    woke = true;
  });
  clock.advance(2s);
  std::this_thread::sleep_for(20ms);
  CHECK_FALSE(woke.load());  // 2 s < 3 s: still asleep
  clock.advance(1s);
  sleeper.join();
  CHECK(woke.load());
  CHECK(clock.now() >= Clock::time_point(3s));
}

TEST_CASE("ScaledClock runs N times faster than real time", "[clock]") {
  const double scale = 200;
  const ScaledClock clock(scale, Clock::time_point(100s));
  CHECK(clock.now() >= Clock::time_point(100s));
  CHECK(clock.real_wait(10s) == 50ms);
  // Bracket the clock readings by real readings: the bounds hold whatever the load.
  const auto r0 = std::chrono::steady_clock::now();
  const auto s0 = clock.now();
  const auto r1 = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(10ms);
  const auto r2 = std::chrono::steady_clock::now();
  const auto s1 = clock.now();
  const auto r3 = std::chrono::steady_clock::now();
  const double sim = thermocell::to_seconds(s1 - s0);
  CHECK(sim >= scale * std::chrono::duration<double>(r2 - r1).count() * (1 - 1e-9));
  CHECK(sim <= scale * std::chrono::duration<double>(r3 - r0).count() * (1 + 1e-9));
  // sleep_until returns only once the clock itself has passed the deadline.
  const auto deadline = clock.now() + 2s;
  clock.sleep_until(deadline);
  CHECK(clock.now() >= deadline);
  CHECK_THROWS_AS(ScaledClock(0), std::invalid_argument);
}

TEST_CASE("Asio timers follow the bound scaled clock", "[clock][asio]") {
  const ScaledClock clock(1000);
  const thermocell::ClockBinding binding(clock);
  boost::asio::io_context io;
  thermocell::AsioTimer timer(io);
  const auto real_start = std::chrono::steady_clock::now();
  timer.expires_after(5s);  // 5 ms of real time
  const auto expiry = timer.expiry();
  bool fired = false;
  Clock::time_point fired_at;
  timer.async_wait([&](const boost::system::error_code& ec) {
    fired = !ec;
    fired_at = clock.now();
  });
  io.run_for(5s);
  CHECK(fired);
  CHECK(fired_at >= expiry);
  CHECK(std::chrono::steady_clock::now() - real_start >= 5ms);
}

TEST_CASE("Asio timers on a manual clock fire only when the clock is advanced", "[clock][asio]") {
  ManualClock clock;
  const thermocell::ClockBinding binding(clock);
  boost::asio::io_context io;
  thermocell::AsioTimer timer(io);
  timer.expires_after(10s);
  bool fired = false;
  timer.async_wait([&](const boost::system::error_code& ec) { fired = !ec; });
  io.run_for(30ms);  // real time passes, clock time does not
  CHECK_FALSE(fired);
  clock.advance(10s);
  io.restart();
  io.run_for(5s);
  CHECK(fired);
}

TEST_CASE("Only one clock can be bound to the Asio timers at a time", "[clock][asio]") {
  const ManualClock first;
  const ManualClock second;
  {
    const thermocell::ClockBinding binding(first);
    CHECK(&thermocell::bound_clock() == &first);
    CHECK_THROWS_AS(thermocell::ClockBinding(second), thermocell::Error);
  }
  const thermocell::ClockBinding rebinding(second);
  CHECK(&thermocell::bound_clock() == &second);
}
