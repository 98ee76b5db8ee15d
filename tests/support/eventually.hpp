#pragma once

#include <chrono>
#include <thread>

namespace thermocell::test {

// Waits up to `timeout` of real time for `condition`, for what another thread or a
// network peer does; the last check decides.
template <class F>
bool eventually(F condition, std::chrono::milliseconds timeout = std::chrono::milliseconds(3000)) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return condition();
}

}  // namespace thermocell::test
