#pragma once

#include <chrono>

// The wait before the next attempt to reach a peer that did not answer: doubling
// from `initial` up to `max`, back to `initial` once an attempt succeeds. One for
// every link that retries (drivers/link's TcpLink, the Aravis camera, MQTT), so
// that they all back off alike.
namespace thermocell {

class Backoff {
 public:
  // Throws Error unless 0 < initial <= max.
  Backoff(std::chrono::milliseconds initial, std::chrono::milliseconds max);

  // The wait before this attempt; the next one waits twice as long, up to max.
  std::chrono::milliseconds next();
  // What next() would return, without counting the attempt.
  std::chrono::milliseconds peek() const { return current_; }
  // After a success: the next failure waits `initial` again.
  void reset() { current_ = initial_; }

 private:
  std::chrono::milliseconds initial_;
  std::chrono::milliseconds max_;
  std::chrono::milliseconds current_;
};

}  // namespace thermocell
