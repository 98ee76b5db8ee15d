#include "drivers/kuka/rsi_server.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <future>
#include <numbers>

#include "core/logging.hpp"
#include "drivers/device.hpp"
#include "reconstruction/geometry/frames.hpp"

namespace thermocell::drivers::kuka {
namespace {

FaultException failure(FaultStatus status, std::string detail) {
  return FaultException(Fault{FaultSource::Robot, status, "RSI: " + std::move(detail)});
}

// The loop's timestamps for latency: CLOCK_MONOTONIC directly, whatever clock the
// daemon runs on, since a scaled clock would scale the latency too.
std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

Rigid3d to_rigid(const rsi::Cartesian& c) { return from_kuka({c.x, c.y, c.z, c.a, c.b, c.c}); }

void raise_max(std::atomic<std::uint64_t>& target, std::uint64_t value) {
  std::uint64_t seen = target.load(std::memory_order_relaxed);
  while (value > seen && !target.compare_exchange_weak(seen, value, std::memory_order_relaxed)) {
  }
}

}  // namespace

double RsiLatency::percentile_us(double p) const {
  if (count == 0) return 0;
  const auto rank = static_cast<std::uint64_t>(std::ceil(std::clamp(p, 0.0, 1.0) * static_cast<double>(count)));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < kBuckets; ++i) {
    seen += buckets[i];
    if (seen >= std::max<std::uint64_t>(rank, 1)) return static_cast<double>(std::min<std::uint64_t>(i + 1, std::max<std::uint64_t>(max_us, 1)));
  }
  return static_cast<double>(max_us);
}

RsiServer::RsiServer(config::RobotLinkConfig link, config::RealtimeConfig realtime, const Clock& clock)
    : link_(std::move(link)), realtime_(realtime), clock_(clock) {}

RsiServer::~RsiServer() { stop(); }

void RsiServer::start() {
  if (running()) return;
  const std::string where = link_.rsi.to_string();
  socket_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (socket_ < 0) throw failure(FaultStatus::ConfigurationError, std::string("cannot open a UDP socket: ") + std::strerror(errno));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(link_.rsi.port);
  if (inet_pton(AF_INET, link_.rsi.host.c_str(), &address.sin_addr) != 1) {
    ::close(socket_);
    socket_ = -1;
    throw failure(FaultStatus::ConfigurationError, "'" + link_.rsi.host + "' is not an IPv4 address");
  }
  if (::bind(socket_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    const int e = errno;
    ::close(socket_);
    socket_ = -1;
    throw failure(FaultStatus::ConfigurationError, "cannot listen on " + where + ": " + std::strerror(e));
  }
  // RSI answers the robot alone: a datagram from anyone else would otherwise steer
  // the reply address and the published pose.
  in_addr robot{};
  if (inet_pton(AF_INET, robot_address(link_).c_str(), &robot) != 1) {
    ::close(socket_);
    socket_ = -1;
    throw failure(FaultStatus::ConfigurationError, "the robot's address '" + robot_address(link_) + "' is not an IPv4 address (RSI is IPv4)");
  }
  robot_ = robot.s_addr;
  socklen_t length = sizeof(address);
  getsockname(socket_, reinterpret_cast<sockaddr*>(&address), &length);
  bound_port_ = ntohs(address.sin_port);

  // The thread applies the real-time policy to itself and reports before looping.
  std::promise<std::string> policy;
  auto policy_result = policy.get_future();
  running_ = true;
  thread_ = std::thread([this, &policy] {
    std::string refused;
    try {
      apply_realtime_policy();
    } catch (const FaultException& e) {
      refused = e.fault().detail;
    }
    policy.set_value(refused);
    if (refused.empty()) loop();
  });
  const std::string refused = policy_result.get();
  if (!refused.empty()) {
    thread_.join();
    running_ = false;
    ::close(socket_);
    socket_ = -1;
    throw failure(FaultStatus::ConfigurationError, refused);
  }
  logging::get("robot")->info("RSI listening on {}:{} (cycle {} ms, sensor type {}, SCHED_FIFO {}, memory locked {})",
                              link_.rsi.host, bound_port_, link_.rsi_cycle_ms, link_.rsi_sensor_type,
                              realtime_granted_.load() ? "yes" : "no", memory_locked_.load() ? "yes" : "no");
}

void RsiServer::apply_realtime_policy() {
  using Policy = config::RealtimeConfig::Policy;
  if (realtime_.policy == Policy::Off) return;
  const bool enforce = realtime_.policy == Policy::Enforce;
  const auto refused = [&](const std::string& what) {
    if (enforce) throw failure(FaultStatus::ConfigurationError, what + " (realtime.policy: enforce)");
    logging::get("robot")->warn("RSI: {}; running without it (realtime.policy: best_effort)", what);
  };
  if (realtime_.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      memory_locked_ = true;
    } else {
      refused(std::string("mlockall refused: ") + std::strerror(errno) + "; raise LimitMEMLOCK or run with CAP_IPC_LOCK");
    }
  }
  if (realtime_.rsi_cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<unsigned>(realtime_.rsi_cpu), &set);
    if (const int e = pthread_setaffinity_np(pthread_self(), sizeof(set), &set); e != 0) {
      refused("CPU " + std::to_string(realtime_.rsi_cpu) + " refused: " + std::strerror(e));
    }
  }
  sched_param param{};
  param.sched_priority = realtime_.rsi_priority;
  if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); e == 0) {
    realtime_granted_ = true;
  } else {
    refused("SCHED_FIFO priority " + std::to_string(realtime_.rsi_priority) + " refused: " + std::strerror(e) +
            "; raise LimitRTPRIO or run with CAP_SYS_NICE");
  }
}

void RsiServer::stop() {
  if (!running_.exchange(false)) return;
  if (thread_.joinable()) thread_.join();
  if (socket_ >= 0) ::close(socket_);
  socket_ = -1;
  sending_ = false;
}

void RsiServer::loop() {
  // Two fixed buffers: the newest datagram stays in one while the next drains into the other.
  alignas(64) char buffers[2][rsi::kMaxPacketBytes + 1];
  alignas(64) char answer[1024];
  sockaddr_in peers[2]{};
  rsi::RobotPacket packet;
  std::uint64_t last_ipoc = 0;
  std::int64_t last_packet_ns = monotonic_ns();
  const std::int64_t silence_ns = static_cast<std::int64_t>(link_.rsi_silence_ms) * 1'000'000;
  pollfd fd{socket_, POLLIN, 0};

  while (running_.load(std::memory_order_relaxed)) {
    // Wake at least every 20 ms to notice stop() and the robot's silence.
    const int ready = ::poll(&fd, 1, 20);
    if (ready <= 0) {
      if (sending_.load(std::memory_order_relaxed) && monotonic_ns() - last_packet_ns > silence_ns) {
        sending_.store(false, std::memory_order_release);
        silences_.fetch_add(1, std::memory_order_relaxed);
      }
      continue;
    }
    // Drain: answer only the newest datagram; every older one is a missed cycle.
    int newest = -1;
    ssize_t newest_size = 0;
    std::uint64_t drained = 0;
    for (int slot = 0;;) {
      socklen_t peer_length = sizeof(peers[slot]);
      const ssize_t n = ::recvfrom(socket_, buffers[slot], sizeof(buffers[slot]), MSG_DONTWAIT,
                                   reinterpret_cast<sockaddr*>(&peers[slot]), &peer_length);
      if (n < 0) break;
      if (peers[slot].sin_addr.s_addr != robot_) {
        // Counted, never answered; the slot is read into again. The event loop logs it.
        foreign_.fetch_add(1, std::memory_order_relaxed);
        last_foreign_.store(ntohl(peers[slot].sin_addr.s_addr), std::memory_order_relaxed);
        continue;
      }
      newest = slot;
      newest_size = n;
      ++drained;
      slot ^= 1;
    }
    if (newest < 0) continue;
    const std::int64_t received_ns = monotonic_ns();
    const Clock::time_point received_at = clock_.now();
    last_packet_ns = received_ns;
    packets_.fetch_add(drained, std::memory_order_relaxed);
    if (drained > 1) missed_.fetch_add(drained - 1, std::memory_order_relaxed);

    if (rsi::parse_robot(std::string_view(buffers[newest], static_cast<std::size_t>(newest_size)), packet) !=
        rsi::ParseError::None) {
      parse_errors_.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (std::string_view(packet.type.data()) != link_.rsi_sensor_type) wrong_type_.fetch_add(1, std::memory_order_relaxed);

    rsi::SensorReply reply;
    reply.type = link_.rsi_sensor_type;
    reply.ipoc = packet.ipoc;
    reply.stop = stop_.load(std::memory_order_relaxed);
    reply.cartesian = correction();
    const rsi::Cartesian& k = reply.cartesian;
    if (k.x != 0 || k.y != 0 || k.z != 0 || k.a != 0 || k.b != 0 || k.c != 0) {
      reply.correction = rsi::SensorReply::Correction::CartesianRKorr;
    }
    const std::size_t length = rsi::write_sensor(reply, answer, sizeof(answer));
    if (length > 0 &&
        ::sendto(socket_, answer, length, 0, reinterpret_cast<const sockaddr*>(&peers[newest]), sizeof(peers[newest])) ==
            static_cast<ssize_t>(length)) {
      answered_.fetch_add(1, std::memory_order_relaxed);
    }
    const std::int64_t sent_ns = monotonic_ns();
    count_cycle(packet, sent_ns - received_ns, last_ipoc);
    last_ipoc = packet.ipoc;
    publish(packet, received_at);
    if (packet.has_actual) watch_standstill(packet.actual);
    sending_.store(true, std::memory_order_release);
  }
}

rsi::Cartesian RsiServer::correction() const {
  // The correction as last set; a torn read is retried (set_correction is rare).
  for (;;) {
    const std::uint64_t before = correction_sequence_.load(std::memory_order_acquire);
    if (before & 1U) continue;
    const rsi::Cartesian k{correction_[0].load(std::memory_order_relaxed), correction_[1].load(std::memory_order_relaxed),
                           correction_[2].load(std::memory_order_relaxed), correction_[3].load(std::memory_order_relaxed),
                           correction_[4].load(std::memory_order_relaxed), correction_[5].load(std::memory_order_relaxed)};
    std::atomic_thread_fence(std::memory_order_acquire);
    if (correction_sequence_.load(std::memory_order_relaxed) == before) return k;
  }
}

// Book-keeping after the answer is on its way: latency, late answers, the cycles the
// IPOC says were missed, the robot's own delay count.
void RsiServer::count_cycle(const rsi::RobotPacket& packet, std::int64_t answer_ns, std::uint64_t last_ipoc) {
  const std::int64_t late_ns = static_cast<std::int64_t>(link_.rsi_late_reply_us) * 1000;
  const std::uint64_t cycle = static_cast<std::uint64_t>(link_.rsi_cycle_ms);
  const auto latency_us = static_cast<std::uint64_t>(std::max<std::int64_t>(0, answer_ns) / 1000);
  latency_buckets_[std::min<std::uint64_t>(latency_us, RsiLatency::kBuckets - 1)].fetch_add(1, std::memory_order_relaxed);
  raise_max(latency_max_us_, latency_us);
  if (answer_ns > late_ns) late_.fetch_add(1, std::memory_order_relaxed);
  if (last_ipoc != 0 && packet.ipoc > last_ipoc + cycle) {
    // IPOC counts milliseconds: a gap of k cycles means k - 1 packets never arrived.
    missed_.fetch_add((packet.ipoc - last_ipoc) / cycle - 1, std::memory_order_relaxed);
  }
  if (packet.has_delay) {
    robot_delay_.store(packet.delay, std::memory_order_relaxed);
    if (packet.delay > max_robot_delay_.load(std::memory_order_relaxed)) {
      max_robot_delay_.store(packet.delay, std::memory_order_relaxed);
    }
  }
}

void RsiServer::publish(const rsi::RobotPacket& packet, Clock::time_point received_at) {
  const std::uint64_t sequence = sample_sequence_.load(std::memory_order_relaxed);
  sample_sequence_.store(sequence + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  const rsi::Cartesian& c = packet.actual;
  const double values[12] = {c.x, c.y, c.z, c.a, c.b, c.c,
                             packet.axes_actual[0], packet.axes_actual[1], packet.axes_actual[2],
                             packet.axes_actual[3], packet.axes_actual[4], packet.axes_actual[5]};
  for (std::size_t i = 0; i < 12; ++i) sample_values_[i].store(values[i], std::memory_order_relaxed);
  sample_received_ns_.store(received_at.time_since_epoch().count(), std::memory_order_relaxed);
  sample_ipoc_.store(packet.ipoc, std::memory_order_relaxed);
  sample_sequence_.store(sequence + 2, std::memory_order_release);
}

std::optional<RsiSample> RsiServer::latest() const {
  for (;;) {
    const std::uint64_t before = sample_sequence_.load(std::memory_order_acquire);
    if (before == 0) return std::nullopt;
    if (before & 1U) continue;
    RsiSample s;
    double v[12];
    for (std::size_t i = 0; i < 12; ++i) v[i] = sample_values_[i].load(std::memory_order_relaxed);
    s.received_at = Clock::time_point(Clock::duration(sample_received_ns_.load(std::memory_order_relaxed)));
    s.ipoc = sample_ipoc_.load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (sample_sequence_.load(std::memory_order_relaxed) != before) continue;
    s.actual = {v[0], v[1], v[2], v[3], v[4], v[5]};
    for (std::size_t i = 0; i < 6; ++i) s.axes[i] = v[6 + i];
    return s;
  }
}

bool RsiServer::set_correction(const rsi::Cartesian& wanted) {
  const double mm = link_.rsi_max_correction_mm, deg = link_.rsi_max_correction_deg;
  const double values[6] = {std::clamp(wanted.x, -mm, mm),   std::clamp(wanted.y, -mm, mm),
                            std::clamp(wanted.z, -mm, mm),   std::clamp(wanted.a, -deg, deg),
                            std::clamp(wanted.b, -deg, deg), std::clamp(wanted.c, -deg, deg)};
  const bool clamped = values[0] != wanted.x || values[1] != wanted.y || values[2] != wanted.z ||
                       values[3] != wanted.a || values[4] != wanted.b || values[5] != wanted.c;
  if (clamped) clamped_.fetch_add(1, std::memory_order_relaxed);
  const std::uint64_t sequence = correction_sequence_.load(std::memory_order_relaxed);
  correction_sequence_.store(sequence + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  for (std::size_t i = 0; i < 6; ++i) correction_[i].store(values[i], std::memory_order_relaxed);
  correction_sequence_.store(sequence + 2, std::memory_order_release);
  return !clamped;
}

void RsiServer::mark_standstill() { standstill_epoch_.fetch_add(1, std::memory_order_release); }

void RsiServer::watch_standstill(const rsi::Cartesian& actual) {
  const std::uint64_t epoch = standstill_epoch_.load(std::memory_order_acquire);
  if (epoch != standstill_seen_epoch_) {
    standstill_seen_epoch_ = epoch;
    standstill_has_reference_ = false;
    standstill_settle_ = kStandstillSettleSamples;
  }
  if (!standstill_has_reference_) {
    // The mark follows the in-position message, which comes over EKI; a packet the
    // robot sent over RSI while still arriving may be read after it (two sockets,
    // no order between them; seen in a loaded dry run as 1.96 mm of "movement").
    // The reference is a few cycles later, when no such packet can be left.
    if (standstill_settle_ > 0) {
      --standstill_settle_;
      return;
    }
    standstill_reference_ = actual;
    standstill_reference_pose_ = to_rigid(actual);  // once per mark, not every cycle
    standstill_has_reference_ = true;
    standstill_samples_.store(0, std::memory_order_relaxed);
    standstill_translation_.store(0, std::memory_order_relaxed);
    standstill_rotation_.store(0, std::memory_order_relaxed);
    standstill_stats_epoch_.store(epoch, std::memory_order_release);
  }
  const rsi::Cartesian& r = standstill_reference_;
  const double translation = std::hypot(actual.x - r.x, actual.y - r.y, actual.z - r.z);
  const double rotation = rotation_angle_between(standstill_reference_pose_, to_rigid(actual)) * 180 / std::numbers::pi;
  if (translation > standstill_translation_.load(std::memory_order_relaxed)) {
    standstill_translation_.store(translation, std::memory_order_relaxed);
  }
  if (rotation > standstill_rotation_.load(std::memory_order_relaxed)) {
    standstill_rotation_.store(rotation, std::memory_order_relaxed);
  }
  standstill_samples_.fetch_add(1, std::memory_order_release);
}

RsiStandstill RsiServer::standstill() const {
  RsiStandstill s;
  // Until the loop has taken the reference of the latest mark(), nothing is known.
  if (standstill_stats_epoch_.load(std::memory_order_acquire) != standstill_epoch_.load(std::memory_order_acquire)) return s;
  s.samples = standstill_samples_.load(std::memory_order_acquire);
  s.max_translation_mm = standstill_translation_.load(std::memory_order_relaxed);
  s.max_rotation_deg = standstill_rotation_.load(std::memory_order_relaxed);
  return s;
}

RsiStatistics RsiServer::statistics() const {
  RsiStatistics s;
  s.packets = packets_.load();
  s.answered = answered_.load();
  s.late_replies = late_.load();
  s.missed_cycles = missed_.load();
  s.parse_errors = parse_errors_.load();
  s.wrong_type = wrong_type_.load();
  s.foreign_packets = foreign_.load();
  s.last_foreign_sender = last_foreign_.load();
  s.robot_delay = robot_delay_.load();
  s.max_robot_delay = max_robot_delay_.load();
  s.silences = silences_.load();
  s.clamped_corrections = clamped_.load();
  s.robot_sending = sending_.load();
  s.realtime = realtime_granted_.load();
  s.memory_locked = memory_locked_.load();
  return s;
}

RsiLatency RsiServer::latency() const {
  RsiLatency l;
  for (std::size_t i = 0; i < RsiLatency::kBuckets; ++i) {
    l.buckets[i] = latency_buckets_[i].load(std::memory_order_relaxed);
    l.count += l.buckets[i];
  }
  l.max_us = latency_max_us_.load(std::memory_order_relaxed);
  return l;
}

}  // namespace thermocell::drivers::kuka
