#include "drivers/lamps/modbus_lamps.hpp"

#include <modbus.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/address.hpp>

#include <cerrno>
#include <cmath>
#include <numbers>

#include "core/logging.hpp"

namespace thermocell::drivers {
namespace {

modbus_t* ctx(void* p) { return static_cast<modbus_t*>(p); }

constexpr std::uint8_t kReadHoldingRegisters = 0x03;
constexpr std::uint8_t kWriteMultipleRegisters = 0x10;

// Modbus exceptions in the vocabulary of the sequencer (drivers/device.hpp).
FaultStatus status_of(modbus::ExceptionCode code) {
  switch (code) {
    case modbus::ExceptionCode::ServerDeviceFailure: return FaultStatus::DeviceFault;
    case modbus::ExceptionCode::ServerDeviceBusy:
    case modbus::ExceptionCode::Acknowledge: return FaultStatus::Timeout;
    case modbus::ExceptionCode::GatewayPathUnavailable:
    case modbus::ExceptionCode::GatewayTargetFailedToRespond: return FaultStatus::Disconnected;
    default: return FaultStatus::ProtocolError;
  }
}

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace

ModbusLamps::ModbusLamps(boost::asio::io_context& io, config::LampsConfig config, const Clock& clock)
    : io_(io),
      config_(std::move(config)),
      clock_(clock),
      request_timer_(io),
      keepalive_timer_(io),
      setpoint_timer_(io),
      reconnect_timer_(io) {
  // The context frames requests and parses answers; it never opens a socket itself.
  modbus_ = modbus_new_tcp(config_.endpoint.host.c_str(), config_.endpoint.port);
  if (modbus_ == nullptr) throw FaultException(error(FaultStatus::ConfigurationError, "cannot create a Modbus context"));
  modbus_set_slave(ctx(modbus_), config_.unit_id);
  const int ms = config_.response_timeout_ms;
  modbus_set_response_timeout(ctx(modbus_), static_cast<std::uint32_t>(ms / 1000), static_cast<std::uint32_t>(ms % 1000) * 1000);
}

ModbusLamps::~ModbusLamps() {
  ++generation_;
  state_ = LifecycleState::Unconfigured;  // no reconnection from a pending timer
  if (modbus_ != nullptr) {
    modbus_set_socket(ctx(modbus_), -1);  // the socket belongs to Asio
    modbus_free(ctx(modbus_));
  }
}

void ModbusLamps::fault(const Fault& e) {
  logging::get("lamps")->error("{}; switching the lamps off", e.to_string());
  if (on_fault_) on_fault_(e);
}

void ModbusLamps::link_failed(FaultStatus status, const std::string& detail) {
  ++generation_;
  state_ = LifecycleState::Error;
  exciting_ = false;
  setpoint_timer_.cancel();
  keepalive_timer_.cancel();
  request_timer_.cancel();
  if (socket_) {
    boost::system::error_code ignored;
    socket_->close(ignored);
    socket_.reset();
  }
  modbus_set_socket(ctx(modbus_), -1);
  const Fault e = error(status, detail);
  fail_pending(e);
  fault(e);
  reconnect_backoff_ = std::chrono::milliseconds(100);
  schedule_reconnect();
}

void ModbusLamps::fail_pending(const Fault& e) {
  in_flight_ = false;
  auto pending = std::move(queue_);
  queue_.clear();
  for (auto& t : pending) t.done(e);
}

void ModbusLamps::schedule_reconnect() {
  // Our own reconnection with a doubling backoff up to 5 s (not libmodbus'
  // MODBUS_ERROR_RECOVERY_LINK, which retries inside a blocking call). A
  // reconnected link switches the lamps off and stays Inactive until the
  // sequencer activates it again.
  reconnect_timer_.expires_after(reconnect_backoff_);
  reconnect_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || state_ != LifecycleState::Error || socket_) return;
    configure(clock_.now() + std::chrono::milliseconds(config_.response_timeout_ms * 5), [this](Result<> r) {
      if (r.ok()) {
        ++reconnects_;
        logging::get("lamps")->info("link to {} restored after a drop; lamps off, waiting to be activated",
                                    config_.endpoint.to_string());
        return;
      }
      state_ = LifecycleState::Error;
      reconnect_backoff_ = std::min(reconnect_backoff_ * 2, std::chrono::milliseconds(5000));
      schedule_reconnect();
    });
  });
}

void ModbusLamps::enqueue(Transaction t) {
  queue_.push_back(std::move(t));
  pump();
}

void ModbusLamps::pump() {
  while (!in_flight_ && !queue_.empty()) {
    if (!socket_) {
      Transaction t = std::move(queue_.front());
      queue_.pop_front();
      t.done(error(FaultStatus::Disconnected, "no link to " + config_.endpoint.to_string()));
      continue;
    }
    if (clock_.now() >= queue_.front().deadline) {
      Transaction t = std::move(queue_.front());
      queue_.pop_front();
      t.done(error(FaultStatus::Timeout, "the request's deadline passed before it could be sent"));
      continue;
    }
    break;
  }
  if (in_flight_ || queue_.empty()) return;
  const Transaction& t = queue_.front();
  // A late answer to an earlier, timed-out request must not pass for this one.
  modbus_flush(ctx(modbus_));
  std::vector<std::uint8_t> raw;
  raw.push_back(static_cast<std::uint8_t>(config_.unit_id));
  raw.insert(raw.end(), t.pdu.begin(), t.pdu.end());
  sent_at_ = clock_.now();
  if (modbus_send_raw_request(ctx(modbus_), raw.data(), static_cast<int>(raw.size())) < 0) {
    link_failed(FaultStatus::Disconnected, std::string("sending to ") + config_.endpoint.to_string() + " failed: " +
                                                modbus_strerror(errno));
    return;
  }
  in_flight_ = true;
  const std::uint64_t generation = generation_;
  const auto response_deadline = std::min(t.deadline, clock_.now() + std::chrono::milliseconds(config_.response_timeout_ms));
  request_timer_.expires_at(response_deadline);
  request_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (ec || generation != generation_ || !in_flight_) return;
    finish(error(FaultStatus::Timeout, "no answer from " + config_.endpoint.to_string() + " within " +
                                           std::to_string(config_.response_timeout_ms) + " ms"));
  });
  socket_->async_wait(boost::asio::socket_base::wait_read, [this, generation](const boost::system::error_code& ec) {
    if (ec || generation != generation_ || !in_flight_) return;
    std::uint8_t rsp[MODBUS_TCP_MAX_ADU_LENGTH];
    const int length = modbus_receive_confirmation(ctx(modbus_), rsp);
    if (length <= 0) {
      link_failed(FaultStatus::Disconnected, std::string("the link to ") + config_.endpoint.to_string() + " dropped: " +
                                                  (length == 0 ? "closed" : modbus_strerror(errno)));
      return;
    }
    request_timer_.cancel();
    const int header = modbus_get_header_length(ctx(modbus_));
    const std::uint8_t function = rsp[header];
    if ((function & 0x80) != 0) {
      const auto code = static_cast<modbus::ExceptionCode>(rsp[header + 1]);
      finish(error(status_of(code), "the device answered function " + std::to_string(function & 0x7F) +
                                        " with Modbus exception " + std::to_string(rsp[header + 1]) + " (" +
                                        std::string(modbus::to_string(code)) + ")"));
      return;
    }
    if (function != queue_.front().pdu[0]) {
      finish(error(FaultStatus::ProtocolError, "answer for function " + std::to_string(function) + " to a request for " +
                                                    std::to_string(queue_.front().pdu[0])));
      return;
    }
    std::vector<std::uint16_t> registers;
    if (function == kReadHoldingRegisters) {
      const int bytes = rsp[header + 1];
      if (header + 2 + bytes > length) {
        finish(error(FaultStatus::ProtocolError, "a truncated register answer"));
        return;
      }
      for (int i = 0; i < bytes / 2; ++i) {
        registers.push_back(static_cast<std::uint16_t>(rsp[header + 2 + 2 * i] << 8 | rsp[header + 3 + 2 * i]));
      }
    }
    finish(std::move(registers));
  });
}

void ModbusLamps::finish(Result<std::vector<std::uint16_t>> result) {
  in_flight_ = false;
  if (result.ok()) min_round_trip_ = std::min(min_round_trip_, clock_.now() - sent_at_);
  Transaction t = std::move(queue_.front());
  queue_.pop_front();
  t.done(std::move(result));
  pump();
}

void ModbusLamps::write(const modbus::Register& reg, double value, Deadline deadline, std::function<void(Result<>)> done) {
  const modbus::Encoded e = modbus::encode(reg, value, config_.register_map.word_order);
  if (!e.ok) {
    done(error(FaultStatus::ConfigurationError, e.error));
    return;
  }
  std::vector<std::uint8_t> pdu = {kWriteMultipleRegisters, static_cast<std::uint8_t>(reg.address >> 8),
                                   static_cast<std::uint8_t>(reg.address & 0xFF), 0, static_cast<std::uint8_t>(e.count),
                                   static_cast<std::uint8_t>(2 * e.count)};
  for (std::size_t w = 0; w < e.count; ++w) {
    pdu.push_back(static_cast<std::uint8_t>(e.words[w] >> 8));
    pdu.push_back(static_cast<std::uint8_t>(e.words[w] & 0xFF));
  }
  enqueue({std::move(pdu), deadline, [done = std::move(done)](Result<std::vector<std::uint16_t>> r) {
             if (r.ok()) {
               done(Done{});
             } else {
               done(r.error());
             }
           }});
}

void ModbusLamps::read_registers(std::uint16_t address, std::uint16_t count, Deadline deadline,
                                 std::function<void(Result<std::vector<std::uint16_t>>)> done) {
  std::vector<std::uint8_t> pdu = {kReadHoldingRegisters, static_cast<std::uint8_t>(address >> 8),
                                   static_cast<std::uint8_t>(address & 0xFF), static_cast<std::uint8_t>(count >> 8),
                                   static_cast<std::uint8_t>(count & 0xFF)};
  enqueue({std::move(pdu), deadline, [count, done = std::move(done)](Result<std::vector<std::uint16_t>> r) {
             if (r.ok() && r.value().size() != count) {
               done(Fault{FaultSource::Lamps, FaultStatus::ProtocolError, "the device sent the wrong number of registers"});
               return;
             }
             done(std::move(r));
           }});
}

void ModbusLamps::poll_status(Deadline deadline, std::function<void(Result<LampReadback>)> done) {
  const LampRegisterMap& map = config_.register_map;
  read_registers(map.status.address, 1, deadline, [this, deadline, done = std::move(done)](auto status) {
    if (!status.ok()) return done(status.error());
    const LampRegisterMap& m = config_.register_map;
    read_registers(m.power_actual.address, static_cast<std::uint16_t>(modbus::word_count(m.power_actual.type)), deadline,
                   [this, bits = status.value()[0], done](auto actual) {
                     if (!actual.ok()) return done(actual.error());
                     const LampRegisterMap& rm = config_.register_map;
                     readback_.measured_pct = modbus::decode(rm.power_actual, actual.value().data(), rm.word_order);
                     readback_.over_temperature = (bits >> rm.over_temperature_bit) & 1;
                     readback_.device_fault = (bits >> rm.device_fault_bit) & 1;
                     readback_.at = clock_.now();
                     done(readback_);
                   });
  });
}

void ModbusLamps::configure(Deadline deadline, Completion<> done) {
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(config_.endpoint.host, ec);
  if (ec) return done(error(FaultStatus::ConfigurationError, "not an IP address: " + config_.endpoint.host));
  // A new link ends whatever the old one had queued or in flight. Left in flight
  // (its response timer is re-armed below for the connection), a request would
  // hold the queue for good: a Reset after a device that stopped answering hung.
  const std::uint64_t generation = ++generation_;
  fail_pending(error(FaultStatus::Disconnected, "the link to " + config_.endpoint.to_string() + " was reopened"));
  socket_.emplace(io_);
  auto finished = std::make_shared<bool>(false);
  request_timer_.expires_at(deadline);
  request_timer_.async_wait([this, generation, finished, done](const boost::system::error_code& e) {
    if (e || *finished || generation != generation_) return;
    *finished = true;
    if (socket_) socket_->close();
    socket_.reset();
    done(error(FaultStatus::Timeout, "no connection to " + config_.endpoint.to_string() + " before the deadline"));
  });
  socket_->async_connect({address, config_.endpoint.port}, [this, generation, finished, deadline,
                                                            done](const boost::system::error_code& e) {
    if (*finished || generation != generation_) return;
    *finished = true;
    request_timer_.cancel();
    if (e) {
      socket_.reset();
      return done(error(FaultStatus::Disconnected, "cannot connect to " + config_.endpoint.to_string() + ": " + e.message()));
    }
    socket_->set_option(boost::asio::socket_base::keep_alive(true));
    socket_->set_option(boost::asio::ip::tcp::no_delay(true));
    modbus_set_socket(ctx(modbus_), socket_->native_handle());
    state_ = LifecycleState::Inactive;
    logging::get("lamps")->info("connected to {}; switching the lamps off in case a previous run left them on",
                                config_.endpoint.to_string());
    off(deadline, [done](Result<LampReadback> r) { r.ok() ? done(Done{}) : done(r.error()); });
  });
}

void ModbusLamps::activate(Deadline deadline, Completion<> done) {
  if (state_ != LifecycleState::Inactive) return done(error(FaultStatus::InvalidState, "activate needs a configured link"));
  write(config_.register_map.watchdog_ms, config_.watchdog_ms, deadline, [this, done](Result<> r) {
    if (!r.ok()) return done(r.error());
    state_ = LifecycleState::Active;
    schedule_keepalive();
    done(Done{});
  });
}

void ModbusLamps::schedule_keepalive() {
  // Telegrams at a quarter of the watchdog time keep the device's watchdog quiet
  // between runs and read its fault bits.
  const std::uint64_t generation = generation_;
  keepalive_timer_.expires_after(std::chrono::milliseconds(std::max(10, config_.watchdog_ms / 4)));
  keepalive_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (ec || generation != generation_ || state_ != LifecycleState::Active) return;
    poll_status(clock_.now() + std::chrono::milliseconds(config_.watchdog_ms / 2), [this, generation](Result<LampReadback> r) {
      if (generation != generation_) return;
      if (r.ok() && (r.value().over_temperature || r.value().device_fault)) {
        const bool hot = r.value().over_temperature;
        off(clock_.now() + std::chrono::milliseconds(config_.watchdog_ms), [](Result<LampReadback>) {});
        fault(error(FaultStatus::DeviceFault, hot ? "the device reports over-temperature" : "the device reports a fault"));
      }
      schedule_keepalive();
    });
  });
}

void ModbusLamps::start(const ExcitationCommand& command, Deadline deadline, Completion<ExcitationStarted> done) {
  if (state_ != LifecycleState::Active) return done(error(FaultStatus::InvalidState, "start needs active lamps"));
  if (config_.register_map.profile == LampRegisterMap::Profile::Setpoint &&
      config_.setpoint_rate_hz < kMinSetpointsPerPeriod * command.frequency_hz) {
    return done(error(FaultStatus::ConfigurationError,
                      "setpoint_rate_hz " + std::to_string(config_.setpoint_rate_hz) + " gives fewer than 50 setpoints per period at " +
                          std::to_string(command.frequency_hz) + " Hz"));
  }
  command_ = command;
  const LampRegisterMap& map = config_.register_map;
  excitation_deadline_ = clock_.now() + command.max_on_time;
  if (map.profile == LampRegisterMap::Profile::Setpoint) {
    // The sine starts one setpoint interval from now, so the first setpoint is on time.
    phase_reference_ = clock_.now() + seconds(1 / config_.setpoint_rate_hz);
    next_setpoint_ = phase_reference_;
    exciting_ = true;
    setpoints_sent_ = 0;
    schedule_setpoint();
    return done(ExcitationStarted{phase_reference_});
  }
  write(*map.frequency_hz, command.frequency_hz, deadline, [this, deadline, done](Result<> r) {
    if (!r.ok()) return done(r.error());
    write(*config_.register_map.amplitude_pct, command_.amplitude_pct, deadline, [this, deadline, done](Result<> a) {
      if (!a.ok()) return done(a.error());
      write(*config_.register_map.offset_pct, command_.offset_pct, deadline, [this, deadline, done](Result<> o) {
        if (!o.ok()) return done(o.error());
        write(*config_.register_map.run, 1, deadline, [this, done](Result<> run) {
          if (!run.ok()) return done(run.error());
          // The device starts its sine when the request arrives: half the fastest
          // round trip of this link after sending (a slow acknowledgement says
          // nothing about the way there).
          phase_reference_ = sent_at_ + min_round_trip_ / 2;
          exciting_ = true;
          done(ExcitationStarted{phase_reference_});
        });
      });
    });
  });
}

void ModbusLamps::schedule_setpoint() {
  const std::uint64_t generation = generation_;
  setpoint_timer_.expires_at(next_setpoint_);
  setpoint_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (ec || generation != generation_ || !exciting_) return;
    if (clock_.now() >= excitation_deadline_) {
      off(clock_.now() + std::chrono::milliseconds(config_.watchdog_ms), [](Result<LampReadback>) {});
      fault(error(FaultStatus::DeviceFault, "the maximum on-time of the run was reached"));
      return;
    }
    // The device holds each setpoint for one interval; the value of the interval's
    // middle keeps the held sine's phase on the reference.
    const double interval = 1 / config_.setpoint_rate_hz;
    const double t = to_seconds(next_setpoint_ - phase_reference_) + interval / 2;
    const double value =
        command_.offset_pct + command_.amplitude_pct * std::cos(2 * std::numbers::pi * command_.frequency_hz * t);
    readback_.commanded_pct = value;
    next_setpoint_ += seconds(interval);
    write(config_.register_map.power_setpoint, value, next_setpoint_, [this, generation](Result<> r) {
      if (generation != generation_) return;
      if (!r.ok()) {
        if (exciting_) fault(r.error());
        return;
      }
      ++setpoints_sent_;
    });
    schedule_setpoint();
  });
}

void ModbusLamps::off(Deadline deadline, Completion<LampReadback> done) {
  exciting_ = false;
  setpoint_timer_.cancel();
  readback_.commanded_pct = 0;
  const LampRegisterMap& map = config_.register_map;
  const auto verify = [this, deadline, done]() {
    // Verified off: the device reads back a zero setpoint (and a stopped generator).
    const LampRegisterMap& m = config_.register_map;
    read_registers(m.power_setpoint.address, 1, deadline, [this, deadline, done](auto setpoint) {
      if (!setpoint.ok()) return done(setpoint.error());
      const LampRegisterMap& rm = config_.register_map;
      const double value = modbus::decode(rm.power_setpoint, setpoint.value().data(), rm.word_order);
      if (value != 0) {
        return done(error(FaultStatus::DeviceFault, "the device still holds setpoint " + std::to_string(value) +
                                                         " % after the off command"));
      }
      poll_status(deadline, done);
    });
  };
  write(map.power_setpoint, 0, deadline, [this, deadline, verify, done](Result<> r) {
    if (!r.ok()) return done(r.error());
    if (!config_.register_map.run) return verify();
    write(*config_.register_map.run, 0, deadline, [verify, done](Result<> run) {
      if (!run.ok()) return done(run.error());
      verify();
    });
  });
}

void ModbusLamps::deactivate(Deadline deadline, Completion<> done) {
  off(deadline, [this, deadline, done](Result<LampReadback> r) {
    if (!r.ok()) return done(r.error());
    keepalive_timer_.cancel();
    write(config_.register_map.watchdog_ms, 0, deadline, [this, done](Result<> w) {
      if (!w.ok()) return done(w.error());
      state_ = LifecycleState::Inactive;
      done(Done{});
    });
  });
}

void ModbusLamps::make_safe(Deadline deadline, Completion<> done) {
  const auto switch_off = [this, deadline, done]() {
    off(deadline, [done](Result<LampReadback> r) { r.ok() ? done(Done{}) : done(r.error()); });
  };
  if (socket_) return switch_off();
  // The link is down: one reconnection within the deadline, then off. If that
  // fails too, the device's own watchdog switches the lamps off.
  configure(deadline, [done](Result<> r) {
    if (!r.ok()) {
      return done(Fault{FaultSource::Lamps, r.error().status,
                              r.error().detail + "; the device's communication watchdog will switch the lamps off"});
    }
    done(Done{});
  });
}

}  // namespace thermocell::drivers
