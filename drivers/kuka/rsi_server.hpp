#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <optional>
#include <thread>

#include "config/cell.hpp"
#include "core/clock.hpp"
#include "protocols/kuka_rsi.hpp"
#include "reconstruction/geometry/rigid.hpp"

// thermocell's side of KUKA RSI: a UDP server on its own thread that answers every
// <Rob> packet of the robot with a <Sen> carrying the same IPOC, well inside the
// 4 ms (IPO_FAST) or 12 ms (IPO) cycle. The loop never allocates, locks or logs:
// the datagram is parsed in place, the answer written into a fixed buffer, and
// everything the rest of the daemon reads (the latest pose, the statistics, the
// standstill watch) is published through atomics.
namespace thermocell::drivers::kuka {

// One published RSI sample: the robot's actual Cartesian pose (RIst, KUKA frame in
// mm and degrees) and when it arrived on the injected clock.
struct RsiSample {
  rsi::Cartesian actual;
  rsi::Axes axes{};
  Clock::time_point received_at;
  std::uint64_t ipoc = 0;
};

struct RsiStatistics {
  std::uint64_t packets = 0;        // <Rob> packets received
  std::uint64_t answered = 0;       // <Sen> answers sent
  std::uint64_t late_replies = 0;   // answered later than late_reply_us after the receive
  std::uint64_t missed_cycles = 0;  // IPOC gaps and packets superseded before they were answered
  std::uint64_t parse_errors = 0;   // datagrams that are no valid <Rob> (not answered: no IPOC to echo)
  std::uint64_t wrong_type = 0;     // packets whose Type is not the configured sensor type
  std::uint64_t foreign_packets = 0;  // datagrams from an address other than the robot's, never answered
  std::uint32_t last_foreign_sender = 0;  // IPv4, host byte order
  std::int64_t robot_delay = 0;     // the robot's own count of late answers (Delay D), latest
  std::int64_t max_robot_delay = 0;
  std::uint64_t silences = 0;       // times the robot stopped sending for silence_ms
  std::uint64_t clamped_corrections = 0;
  bool robot_sending = false;
  bool realtime = false;            // SCHED_FIFO was granted
  bool memory_locked = false;
};

// Receive-to-send latency of the answers, in microsecond buckets up to 20 ms.
struct RsiLatency {
  static constexpr std::size_t kBuckets = 20'000;
  std::uint64_t count = 0;
  double percentile_us(double p) const;  // p in [0, 1]; the upper edge of the bucket
  std::uint64_t max_us = 0;
  std::array<std::uint64_t, kBuckets> buckets{};
};

// Movement since the last mark(), from every sample the loop received.
struct RsiStandstill {
  std::uint64_t samples = 0;
  double max_translation_mm = 0;
  double max_rotation_deg = 0;
};

class RsiServer {
 public:
  RsiServer(config::RobotLinkConfig link, config::RealtimeConfig realtime, const Clock& clock);
  ~RsiServer();
  RsiServer(const RsiServer&) = delete;
  RsiServer& operator=(const RsiServer&) = delete;

  // Binds the configured endpoint (port 0: the system picks one, see port()) and
  // starts the loop. Throws FaultException naming the endpoint when it cannot
  // bind, or when the real-time policy is `enforce` and SCHED_FIFO, the CPU or the
  // memory lock is refused.
  void start();
  void stop();
  bool running() const { return running_.load(std::memory_order_relaxed); }
  std::uint16_t port() const { return bound_port_; }

  // Any thread, lock-free.
  std::optional<RsiSample> latest() const;
  RsiStatistics statistics() const;
  RsiLatency latency() const;
  bool robot_sending() const { return sending_.load(std::memory_order_acquire); }

  // The Cartesian correction (RKorr) sent from the next cycle on, clamped to the
  // configured limits; returns false when it had to be clamped. Zero by default.
  bool set_correction(const rsi::Cartesian& correction);
  // Sets the Stop flag of every answer (the robot's RSI then stops).
  void request_stop(bool stop) { stop_.store(stop, std::memory_order_relaxed); }

  // Standstill watch: mark() makes the next sample the reference.
  void mark_standstill();
  RsiStandstill standstill() const;

 private:
  void loop();
  void publish(const rsi::RobotPacket& packet, Clock::time_point received_at);
  rsi::Cartesian correction() const;
  void count_cycle(const rsi::RobotPacket& packet, std::int64_t answer_ns, std::uint64_t last_ipoc);
  void watch_standstill(const rsi::Cartesian& actual);
  void apply_realtime_policy();

  config::RobotLinkConfig link_;
  config::RealtimeConfig realtime_;
  const Clock& clock_;
  int socket_ = -1;
  std::uint16_t bound_port_ = 0;
  std::uint32_t robot_ = 0;  // the one sender answered (robot_address), network byte order
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> sending_{false};
  std::atomic<bool> stop_{false};

  // Latest sample, single writer (the loop), seqlock: odd while being written.
  std::atomic<std::uint64_t> sample_sequence_{0};
  std::array<std::atomic<double>, 12> sample_values_{};  // RIst X..C, AIPos A1..A6
  std::atomic<std::int64_t> sample_received_ns_{0};
  std::atomic<std::uint64_t> sample_ipoc_{0};

  // Correction, single writer (set_correction), seqlock as above.
  std::atomic<std::uint64_t> correction_sequence_{0};
  std::array<std::atomic<double>, 6> correction_{};

  // Statistics, written by the loop only.
  std::atomic<std::uint64_t> packets_{0}, answered_{0}, late_{0}, missed_{0}, parse_errors_{0}, wrong_type_{0},
      silences_{0}, clamped_{0}, foreign_{0};
  std::atomic<std::uint32_t> last_foreign_{0};
  std::atomic<std::int64_t> robot_delay_{0}, max_robot_delay_{0};
  std::atomic<bool> realtime_granted_{false}, memory_locked_{false};
  std::array<std::atomic<std::uint64_t>, RsiLatency::kBuckets> latency_buckets_{};
  std::atomic<std::uint64_t> latency_max_us_{0};

  // Standstill: mark() bumps the epoch; the loop takes the next sample as reference.
  std::atomic<std::uint64_t> standstill_epoch_{0};
  std::uint64_t standstill_seen_epoch_ = 0;  // loop only
  rsi::Cartesian standstill_reference_;      // loop only
  Rigid3d standstill_reference_pose_;        // loop only, the same as a rigid transform
  bool standstill_has_reference_ = false;    // loop only
  // Samples passed over after a mark before the reference is taken (8 ms at IPO_FAST).
  static constexpr int kStandstillSettleSamples = 2;
  int standstill_settle_ = 0;  // loop only
  std::atomic<std::uint64_t> standstill_stats_epoch_{0};  // the epoch the figures below belong to
  std::atomic<std::uint64_t> standstill_samples_{0};
  std::atomic<double> standstill_translation_{0}, standstill_rotation_{0};
};

}  // namespace thermocell::drivers::kuka
