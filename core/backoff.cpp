#include "core/backoff.hpp"

#include <algorithm>
#include <string>

#include "core/error.hpp"

namespace thermocell {

Backoff::Backoff(std::chrono::milliseconds initial, std::chrono::milliseconds max)
    : initial_(initial), max_(max), current_(initial) {
  if (initial.count() <= 0 || max < initial) {
    throw Error("backoff: the first wait (" + std::to_string(initial.count()) +
                                " ms) must be above 0 and at most the longest (" + std::to_string(max.count()) + " ms)");
  }
}

std::chrono::milliseconds Backoff::next() {
  const std::chrono::milliseconds wait = current_;
  current_ = std::min(current_ * 2, max_);
  return wait;
}

}  // namespace thermocell
