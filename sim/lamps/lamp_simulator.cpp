#include "sim/lamps/lamp_simulator.hpp"

#include <arpa/inet.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <numbers>
#include <vector>

#include "core/error.hpp"

namespace thermocell::sim {
namespace {

modbus_t* ctx(void* p) { return static_cast<modbus_t*>(p); }
modbus_mapping_t* regs(void* p) { return static_cast<modbus_mapping_t*>(p); }

double read_value(modbus_mapping_t* m, const modbus::Register& r, modbus::WordOrder order) {
  return modbus::decode(r, m->tab_registers + r.address, order);
}

void write_value(modbus_mapping_t* m, const modbus::Register& r, double value, modbus::WordOrder order) {
  const modbus::Encoded e = modbus::encode(r, value, order);
  if (!e.ok) return;  // a simulated device saturates silently, like the hardware's register
  for (std::size_t w = 0; w < e.count; ++w) m->tab_registers[r.address + w] = e.words[w];
}

}  // namespace

LampSimulator::LampSimulator(LampRegisterMap map, std::string host, std::uint16_t port, const Clock& clock,
                             LampSimulatorOptions options)
    : map_(std::move(map)), host_(std::move(host)), requested_port_(port), clock_(clock), options_(options) {}

LampSimulator::~LampSimulator() { stop(); }

void LampSimulator::start() {
  context_ = modbus_new_tcp(host_.c_str(), requested_port_);
  if (context_ == nullptr) throw Error("lamp simulator: cannot create a Modbus context for " + host_);
  mapping_ = modbus_mapping_new_start_address(0, 0, 0, 0, 0, map_.span(), 0, 0);
  if (mapping_ == nullptr) throw Error("lamp simulator: cannot allocate the register map");
  // A request arrives whole on loopback: a peer that trickles bytes holds the
  // simulator's loop for at most this long per byte, then loses its connection.
  modbus_set_byte_timeout(ctx(context_), 0, 20'000);
  listen_socket_ = modbus_tcp_listen(ctx(context_), 4);
  if (listen_socket_ < 0) {
    const std::string why = modbus_strerror(errno);
    throw Error("lamp simulator: cannot listen on " + host_ + ":" + std::to_string(requested_port_) + ": " + why);
  }
  sockaddr_in address{};
  socklen_t length = sizeof(address);
  getsockname(listen_socket_, reinterpret_cast<sockaddr*>(&address), &length);
  bound_port_ = ntohs(address.sin_port);
  last_step_ = last_telegram_ = clock_.now();
  running_ = true;
  thread_ = std::thread([this] { serve(); });
}

void LampSimulator::stop() {
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
  if (listen_socket_ >= 0) {
    ::close(listen_socket_);
    listen_socket_ = -1;
  }
  if (mapping_ != nullptr) {
    modbus_mapping_free(regs(mapping_));
    mapping_ = nullptr;
  }
  if (context_ != nullptr) {
    modbus_free(ctx(context_));
    context_ = nullptr;
  }
}

void LampSimulator::serve() {
  std::vector<int> clients;
  std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
  while (running_) {
    if (drop_clients_.exchange(false)) {
      for (int c : clients) ::close(c);
      clients.clear();
    }
    // poll, not select: a descriptor above FD_SETSIZE (a process with many open) is fine.
    std::vector<pollfd> watched;
    watched.push_back({listen_socket_, POLLIN, 0});
    for (int c : clients) watched.push_back({c, POLLIN, 0});
    const int timeout_ms = static_cast<int>(std::max<std::int64_t>(1, std::chrono::duration_cast<std::chrono::milliseconds>(options_.step).count()));
    const int ready = ::poll(watched.data(), watched.size(), timeout_ms);
    if (ready > 0 && (watched[0].revents & POLLIN) != 0) {
      const int client = ::accept4(listen_socket_, nullptr, nullptr, SOCK_CLOEXEC);
      // A device takes a few Modbus clients; more are closed at once.
      if (client >= 0 && clients.size() >= kMaxClients) {
        ::close(client);
      } else if (client >= 0) {
        clients.push_back(client);
      }
    }
    std::size_t slot = 1;
    for (auto it = clients.begin(); ready > 0 && it != clients.end(); ++slot) {
      if (slot >= watched.size() || (watched[slot].revents & (POLLIN | POLLHUP | POLLERR)) == 0) {
        ++it;
        continue;
      }
      modbus_set_socket(ctx(context_), *it);
      const int length = modbus_receive(ctx(context_), query.data());
      if (length > 0 && link_fault_ != LinkFault::None) {
        if (link_fault_ == LinkFault::Garbage) {
          modbus_reply_exception(ctx(context_), query.data(), MODBUS_EXCEPTION_SLAVE_OR_SERVER_FAILURE);
        }
        ++it;
      } else if (length > 0) {
        const auto now = clock_.now();
        step(now);  // registers current before the reply
        modbus_mapping_t* m = regs(mapping_);
        const double setpoint_before = read_value(m, map_.power_setpoint, map_.word_order);
        const double run_before = map_.run ? read_value(m, *map_.run, map_.word_order) : 0;
        modbus_reply(ctx(context_), query.data(), length, m);
        if (ignore_off_) {
          if (read_value(m, map_.power_setpoint, map_.word_order) == 0) {
            write_value(m, map_.power_setpoint, setpoint_before, map_.word_order);
          }
          if (map_.run && read_value(m, *map_.run, map_.word_order) == 0) write_value(m, *map_.run, run_before, map_.word_order);
        }
        ++telegrams_;
        const int function = query[static_cast<std::size_t>(modbus_get_header_length(ctx(context_)))];
        if (function == 0x06 || function == 0x10) {
          std::lock_guard lock(history_mutex_);
          write_times_.push_back(now);
          if (write_times_.size() > options_.history_samples) write_times_.pop_front();
        }
        last_telegram_ = now;
        after_request(now);
        ++it;
      } else if (length == -1) {
        ::close(*it);
        it = clients.erase(it);
      } else {
        ++it;  // a request for another unit: ignored, as a device on a gateway would
      }
    }
    step(clock_.now());
  }
  for (int c : clients) ::close(c);
}

void LampSimulator::after_request(Clock::time_point now) {
  modbus_mapping_t* m = regs(mapping_);
  if (map_.run) {
    const bool run = read_value(m, *map_.run, map_.word_order) >= 0.5;
    if (run && !run_) {
      std::lock_guard lock(history_mutex_);
      run_started_ = now;  // the generator's sine starts at zero phase
    }
    run_ = run;
  }
}

void LampSimulator::step(Clock::time_point now) {
  modbus_mapping_t* m = regs(mapping_);
  const double watchdog_ms = read_value(m, map_.watchdog_ms, map_.word_order);
  if (watchdog_ms > 0 && now - last_telegram_ > std::chrono::duration<double, std::milli>(watchdog_ms)) {
    // The device's communication watchdog: power to 0 % and the setpoint cleared.
    if (commanded_.load() > 0 || run_) ++watchdog_trips_;
    write_value(m, map_.power_setpoint, 0, map_.word_order);
    if (map_.run) write_value(m, *map_.run, 0, map_.word_order);
    run_ = false;
    last_telegram_ = now;  // one trip per silence
  }
  double commanded = 0;
  if (map_.profile == LampRegisterMap::Profile::Setpoint) {
    commanded = read_value(m, map_.power_setpoint, map_.word_order);
  } else if (run_ && run_started_) {
    const double f = read_value(m, *map_.frequency_hz, map_.word_order);
    const double amplitude = read_value(m, *map_.amplitude_pct, map_.word_order);
    const double offset = read_value(m, *map_.offset_pct, map_.word_order);
    commanded = offset + amplitude * std::cos(2 * std::numbers::pi * f * to_seconds(now - *run_started_));
  }
  // The device's maximum on-time, where its map has one: continuous power for
  // longer than it is switched off (setpoint and run cleared), as by the watchdog.
  if (map_.max_on_time_s) {
    const double limit_s = read_value(m, *map_.max_on_time_s, map_.word_order);
    if (commanded <= 0) {
      on_since_.reset();
    } else if (!on_since_) {
      on_since_ = now;
    } else if (limit_s > 0 && to_seconds(now - *on_since_) > limit_s) {
      ++max_on_trips_;
      write_value(m, map_.power_setpoint, 0, map_.word_order);
      if (map_.run) write_value(m, *map_.run, 0, map_.word_order);
      run_ = false;
      on_since_.reset();
      commanded = 0;
    }
  }
  if (over_temperature_ || device_fault_) commanded = 0;  // the controller switches off by itself
  commanded = std::clamp(commanded, 0.0, 100.0);
  commanded_ = commanded;
  const double dt = std::max(0.0, to_seconds(now - last_step_));
  last_step_ = now;
  const double alpha = options_.time_constant_s > 0 ? 1 - std::exp(-dt / options_.time_constant_s) : 1.0;
  const double radiated = radiated_.load() + alpha * (commanded - radiated_.load());
  radiated_ = radiated;
  write_value(m, map_.power_actual, radiated, map_.word_order);
  std::uint16_t status = 0;
  if (radiated > 0.5) status |= static_cast<std::uint16_t>(1u << map_.on_bit);
  if (over_temperature_) status |= static_cast<std::uint16_t>(1u << map_.over_temperature_bit);
  if (device_fault_) status |= static_cast<std::uint16_t>(1u << map_.device_fault_bit);
  m->tab_registers[map_.status.address] = status;
  std::lock_guard lock(history_mutex_);
  history_.emplace_back(now, radiated);
  if (history_.size() > options_.history_samples) history_.pop_front();
}

double LampSimulator::radiated_pct_at(Clock::time_point t) const {
  std::lock_guard lock(history_mutex_);
  if (history_.empty() || t < history_.front().first) return 0;
  const auto after = std::lower_bound(history_.begin(), history_.end(), t,
                                      [](const auto& sample, Clock::time_point time) { return sample.first < time; });
  if (after == history_.end()) return history_.back().second;
  if (after == history_.begin()) return after->second;
  const auto before = std::prev(after);
  const double span = to_seconds(after->first - before->first);
  const double f = span > 0 ? to_seconds(t - before->first) / span : 0;
  return before->second + f * (after->second - before->second);
}

std::vector<Clock::time_point> LampSimulator::write_times() const {
  std::lock_guard lock(history_mutex_);
  return {write_times_.begin(), write_times_.end()};
}

std::optional<Clock::time_point> LampSimulator::generator_started_at() const {
  std::lock_guard lock(history_mutex_);
  return run_started_;
}

}  // namespace thermocell::sim
