#include "drivers/lamps/modbus_lamps.hpp"

#include <cmath>
#include <numbers>

#include "core/logging.hpp"

namespace thermocell::drivers {
namespace {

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

TcpLinkSettings link_settings(const config::LampsConfig& c) {
  TcpLinkSettings s = TcpLinkSettings::to("lamps", FaultSource::Lamps, c.endpoint, std::chrono::milliseconds(c.response_timeout_ms * 5));
  s.keep_alive = true;
  return s;
}

}  // namespace

ModbusLamps::ModbusLamps(boost::asio::io_context& io, config::LampsConfig config, const Clock& clock)
    : config_((config.check(), std::move(config))),
      clock_(clock),
      link_(io, link_settings(config_)),
      queue_(io, clock, link_, {1, std::chrono::milliseconds(config_.response_timeout_ms)},
             {.send = [this](RequestQueue<Transaction>::Id id, Transaction& t) { return send(static_cast<std::uint16_t>(id), t); },
              .expired = nullptr}),
      keepalive_timer_(io),
      setpoint_timer_(io),
      max_on_timer_(io),
      off_check_timer_(io) {
  link_.set_handlers({[this] { reconnected(); }, [this](std::string_view bytes) { on_data(bytes); },
                      [this](const std::string& why) {
                        link_failed(FaultStatus::Disconnected, "the link to " + config_.endpoint.to_string() + " dropped: " + why);
                      }});
}

ModbusLamps::~ModbusLamps() {
  ++generation_;
  link_.close();
}

void ModbusLamps::fault(const Fault& e) {
  raise_fault(e);  // the cell goes safe first; the log may wait on its disk
  logging::get("lamps")->error("{}; switching the lamps off", e.to_string());
}

void ModbusLamps::link_failed(FaultStatus status, const std::string& detail) {
  ++generation_;
  exciting_ = false;
  setpoint_timer_.cancel();
  keepalive_timer_.cancel();
  max_on_timer_.cancel();
  framer_.reset();
  const Fault e = error(status, detail);
  queue_.fail_all(e);
  fault(e);
}

void ModbusLamps::reconnected() {
  // The link came back by itself (doubling backoff up to 5 s): the lamps are
  // switched off, and the driver waits, Inactive, to be activated again.
  logging::get("lamps")->info("connected to {} again; switching the lamps off", config_.endpoint.to_string());
  off(clock_.now() + std::chrono::milliseconds(config_.response_timeout_ms * 5), [this](Result<LampReadback> r) {
    if (!r.ok()) return;
    ++reconnects_;
    recovered();
    logging::get("lamps")->info("link to {} restored after a drop; lamps off, waiting to be activated",
                                config_.endpoint.to_string());
  });
}

Result<> ModbusLamps::send(std::uint16_t transaction, const Transaction& t) {
  const Clock::time_point now = clock_.now();
  // The device's watchdog counts from its last telegram: a longer silence during a
  // run (a stalled loop or link) has switched the lamps off there, and the record
  // is dark from then on. The keep-alive reports it (schedule_keepalive).
  if (exciting_ && sent_at_ != Clock::time_point{}) longest_silence_ = std::max(longest_silence_, now - sent_at_);
  sent_at_ = now;
  return link_.send(modbus::encode_adu({transaction, static_cast<std::uint8_t>(config_.unit_id), t.pdu}));
}

void ModbusLamps::on_data(std::string_view bytes) {
  modbus::AduFramer::Out out = framer_.feed(bytes);
  for (modbus::Adu& adu : out.adus) {
    const auto id = queue_.oldest();
    if (!id || static_cast<std::uint16_t>(*id) != adu.transaction) {
      ++stale_answers_;
      logging::get("lamps")->debug("answer with transaction {} from {} matches no request in flight; ignored",
                                   adu.transaction, config_.endpoint.to_string());
      continue;
    }
    queue_.answer(*id, [&](Transaction& t) {
      Result<std::vector<std::uint16_t>> result = decode_answer(t, adu.pdu);
      if (result.ok()) min_round_trip_ = std::min(min_round_trip_, clock_.now() - sent_at_);
      t.done(std::move(result));
    });
  }
  if (!out.error.empty()) link_.drop(out.error);
}

Result<std::vector<std::uint16_t>> ModbusLamps::decode_answer(const Transaction& t, const std::vector<std::uint8_t>& rsp) const {
  if (rsp.empty()) return error(FaultStatus::ProtocolError, "an answer without a function code");
  const std::uint8_t function = rsp[0];
  if ((function & 0x80) != 0) {
    const auto code = static_cast<modbus::ExceptionCode>(rsp.size() > 1 ? rsp[1] : 0);
    return error(status_of(code), "the device answered function " + std::to_string(function & 0x7F) +
                                      " with Modbus exception " + std::to_string(static_cast<int>(code)) + " (" +
                                      std::string(modbus::to_string(code)) + ")");
  }
  if (function != t.pdu[0]) {
    return error(FaultStatus::ProtocolError,
                 "answer for function " + std::to_string(function) + " to a request for " + std::to_string(t.pdu[0]));
  }
  std::vector<std::uint16_t> registers;
  if (function == kReadHoldingRegisters) {
    const std::size_t bytes = rsp.size() > 1 ? rsp[1] : 0;
    if (rsp.size() < 2 + bytes || bytes % 2 != 0) return error(FaultStatus::ProtocolError, "a truncated register answer");
    for (std::size_t i = 0; i < bytes / 2; ++i) {
      registers.push_back(static_cast<std::uint16_t>(rsp[2 + 2 * i] << 8 | rsp[3 + 2 * i]));
    }
  }
  return registers;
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
  queue_.push({std::move(pdu),
               [done = std::move(done)](Result<std::vector<std::uint16_t>> r) {
                 if (r.ok()) {
                   done(Done{});
                 } else {
                   done(r.error());
                 }
               }},
              deadline);
}

void ModbusLamps::read_registers(std::uint16_t address, std::uint16_t count, Deadline deadline,
                                 std::function<void(Result<std::vector<std::uint16_t>>)> done) {
  std::vector<std::uint8_t> pdu = {kReadHoldingRegisters, static_cast<std::uint8_t>(address >> 8),
                                   static_cast<std::uint8_t>(address & 0xFF), static_cast<std::uint8_t>(count >> 8),
                                   static_cast<std::uint8_t>(count & 0xFF)};
  queue_.push({std::move(pdu),
               [count, done = std::move(done)](Result<std::vector<std::uint16_t>> r) {
                 if (r.ok() && r.value().size() != count) {
                   done(Fault{FaultSource::Lamps, FaultStatus::ProtocolError, "the device sent the wrong number of registers"});
                   return;
                 }
                 done(std::move(r));
               }},
              deadline);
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

void ModbusLamps::on_configure(Deadline deadline, Completion<> done) {
  const auto switch_off = [this, deadline, done] {
    logging::get("lamps")->info("connected to {}; switching the lamps off in case a previous run left them on",
                                config_.endpoint.to_string());
    off(deadline, [done](Result<LampReadback> r) { r.ok() ? done(Done{}) : done(r.error()); });
  };
  // A new link ends whatever the old one had queued or in flight. Left in flight,
  // a request would hold the queue for good: a Reset after a device that stopped
  // answering hung.
  ++generation_;
  keepalive_active_ = false;
  keepalive_timer_.cancel();
  setpoint_timer_.cancel();
  exciting_ = false;
  link_.close();
  framer_.reset();
  queue_.fail_all(error(FaultStatus::Disconnected, "the link to " + config_.endpoint.to_string() + " was reopened"));
  link_.open([this, switch_off, done](Result<> connected) {
    if (!connected.ok()) return done(connected.error());
    switch_off();
  });
}

void ModbusLamps::on_activate(Deadline deadline, Completion<> done) {
  write(config_.register_map.watchdog_ms, config_.watchdog_ms, deadline, [this, deadline, done](Result<> r) {
    if (!r.ok()) return done(r.error());
    const auto keep_alive = [this, done] {
      keepalive_active_ = true;
      schedule_keepalive();
      done(Done{});
    };
    if (!config_.register_map.max_on_time_s) return keep_alive();
    // The device's own maximum on-time as well as ours (arm_max_on_time): it holds
    // when the daemon's timer does not run (a hung or killed daemon whose
    // keep-alive another client feeds).
    write(*config_.register_map.max_on_time_s, config_.max_on_time_s, deadline, [done, keep_alive](Result<> w) {
      if (!w.ok()) return done(w.error());
      keep_alive();
    });
  });
}

void ModbusLamps::schedule_keepalive() {
  // Telegrams at a quarter of the watchdog time keep the device's watchdog quiet
  // between runs and read its fault bits.
  const std::uint64_t generation = generation_;
  keepalive_timer_.expires_after(std::chrono::milliseconds(std::max(10, config_.watchdog_ms / 4)));
  keepalive_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (ec || generation != generation_ || !keepalive_active_) return;
    const Deadline deadline = clock_.now() + std::chrono::milliseconds(config_.watchdog_ms / 2);
    poll_status(deadline, [this, generation, deadline](Result<LampReadback> r) {
      if (generation != generation_) return;
      if (r.ok() && (r.value().over_temperature || r.value().device_fault)) {
        const bool hot = r.value().over_temperature;
        off(clock_.now() + std::chrono::milliseconds(config_.watchdog_ms), [](Result<LampReadback>) {});
        fault(error(FaultStatus::DeviceFault, hot ? "the device reports over-temperature" : "the device reports a fault"));
      }
      if (!exciting_) return schedule_keepalive();
      check_excitation_running(deadline, [this, generation] {
        if (generation == generation_) schedule_keepalive();
      });
    });
  });
}

// During a run, whether the device still excites: a device that stopped by itself
// (its communication watchdog, its own maximum on-time) answers every request and
// reports no fault, while the lamps are dark and the record it lights is void.
void ModbusLamps::check_excitation_running(Deadline deadline, std::function<void()> then) {
  const auto stopped = [this](const std::string& why) {
    off(clock_.now() + std::chrono::milliseconds(config_.watchdog_ms), [](Result<LampReadback>) {});
    fault(error(FaultStatus::DeviceFault, why));
  };
  const auto silence_ms = std::chrono::duration_cast<std::chrono::milliseconds>(longest_silence_).count();
  if (silence_ms > config_.watchdog_ms) {
    stopped("no telegram went to the device for " + std::to_string(silence_ms) + " ms during the run, longer than its watchdog (" +
            std::to_string(config_.watchdog_ms) + " ms): the device has switched the lamps off");
    return then();
  }
  const LampRegisterMap& m = config_.register_map;
  if (!m.run) return then();
  read_registers(m.run->address, static_cast<std::uint16_t>(modbus::word_count(m.run->type)), deadline,
                 [this, stopped, then = std::move(then)](auto run) {
                   const LampRegisterMap& rm = config_.register_map;
                   if (exciting_ && run.ok() && modbus::decode(*rm.run, run.value().data(), rm.word_order) == 0) {
                     stopped("the device's sine generator stopped by itself during the run (its watchdog or its own "
                             "maximum on-time): the lamps are off");
                   }
                   then();
                 });
}

void ModbusLamps::start(const ExcitationCommand& command, Deadline deadline, Completion<ExcitationStarted> done) {
  if (state() != LifecycleState::Active) return done(error(FaultStatus::InvalidState, "start needs active lamps"));
  if (config_.register_map.profile == LampRegisterMap::Profile::Setpoint &&
      config_.setpoint_rate_hz < kMinSetpointsPerPeriod * command.frequency_hz) {
    return done(error(FaultStatus::ConfigurationError,
                      "setpoint_rate_hz " + std::to_string(config_.setpoint_rate_hz) + " gives fewer than 50 setpoints per period at " +
                          std::to_string(command.frequency_hz) + " Hz"));
  }
  command_ = command;
  const LampRegisterMap& map = config_.register_map;
  // The run's own bound, never above lamps.max_on_time_s: whatever the plan asks,
  // the daemon switches the lamps off by itself then, in both profiles.
  excitation_deadline_ = clock_.now() + std::min(command.max_on_time, seconds(config_.max_on_time_s));
  arm_max_on_time();
  if (map.profile == LampRegisterMap::Profile::Setpoint) {
    // The sine starts one setpoint interval from now, so the first setpoint is on time.
    phase_reference_ = clock_.now() + seconds(1 / config_.setpoint_rate_hz);
    next_setpoint_ = phase_reference_;
    exciting_ = true;
    longest_silence_ = {};
    setpoints_sent_ = 0;
    late_in_a_row_ = 0;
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
          // nothing about the way there). It may have started anywhere up to the
          // acknowledgement: that is the uncertainty.
          phase_reference_ = sent_at_ + min_round_trip_ / 2;
          exciting_ = true;
          longest_silence_ = {};
          done(ExcitationStarted{phase_reference_, (clock_.now() - sent_at_) - min_round_trip_ / 2});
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
      if (r.ok()) {
        ++setpoints_sent_;
        late_in_a_row_ = 0;
        return;
      }
      // A setpoint that could not leave before the next one was due is skipped:
      // the device holds the last one for another interval. Only a run of them,
      // or a failed request, ends the excitation.
      const bool late = r.error().status == FaultStatus::Timeout && r.error().detail == kDeadlinePassedUnsent;
      if (late && ++late_in_a_row_ <= kMaxLateSetpointsInARow) {
        ++setpoints_late_;
        return;
      }
      if (exciting_) fault(r.error());
    });
    schedule_setpoint();
  });
}

void ModbusLamps::arm_max_on_time() {
  const std::uint64_t generation = generation_;
  max_on_timer_.expires_at(excitation_deadline_);
  max_on_timer_.async_wait([this, generation](const boost::system::error_code& ec) {
    if (ec || generation != generation_ || !exciting_) return;
    off(clock_.now() + std::chrono::milliseconds(config_.watchdog_ms), [](Result<LampReadback>) {});
    fault(error(FaultStatus::DeviceFault, "the maximum on-time of the run was reached"));
  });
}

void ModbusLamps::off(Deadline deadline, Completion<LampReadback> user_done) {
  exciting_ = false;
  setpoint_timer_.cancel();
  max_on_timer_.cancel();
  readback_.commanded_pct = 0;
  const auto done = [this, user_done = std::move(user_done)](Result<LampReadback> r) {
    if (!r.ok()) {
      off_not_confirmed(r.error());
    } else if (unconfirmed_off_) {
      logging::get("lamps")->info("the lamps' off is confirmed by the device; the alarm clears");
      unconfirmed_off_.reset();
    }
    user_done(std::move(r));
  };
  const LampRegisterMap& map = config_.register_map;
  const auto verify = [this, deadline, done]() {
    confirm_off(deadline, [this, deadline, done](Result<> confirmed) {
      if (!confirmed.ok()) return done(confirmed.error());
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

void ModbusLamps::confirm_off(Deadline deadline, std::function<void(Result<>)> done) {
  // Off at the device: it reads back a zero setpoint and, with a generator, a
  // stopped sine. The actual power follows the filament's lag and is only recorded.
  const LampRegisterMap& m = config_.register_map;
  read_registers(m.power_setpoint.address, static_cast<std::uint16_t>(modbus::word_count(m.power_setpoint.type)), deadline,
                 [this, deadline, done](auto setpoint) {
                   if (!setpoint.ok()) return done(setpoint.error());
                   const LampRegisterMap& rm = config_.register_map;
                   const double value = modbus::decode(rm.power_setpoint, setpoint.value().data(), rm.word_order);
                   if (value != 0) {
                     return done(error(FaultStatus::DeviceFault, "the device still holds setpoint " + std::to_string(value) +
                                                                      " % after the off command"));
                   }
                   if (!rm.run) return done(Done{});
                   read_registers(rm.run->address, static_cast<std::uint16_t>(modbus::word_count(rm.run->type)), deadline,
                                  [this, done](auto run) {
                                    if (!run.ok()) return done(run.error());
                                    const LampRegisterMap& r = config_.register_map;
                                    if (modbus::decode(*r.run, run.value().data(), r.word_order) != 0) {
                                      return done(error(FaultStatus::DeviceFault,
                                                        "the device's sine generator still runs after the off command"));
                                    }
                                    done(Done{});
                                  });
                 });
}

// An off the device did not confirm: the lamps may be on. Silence lets the device's
// communication watchdog switch them off (the keep-alive would feed it); every two
// watchdog periods one read checks whether they are off now.
void ModbusLamps::off_not_confirmed(const Fault& why) {
  if (!unconfirmed_off_) {
    logging::get("lamps")->error("the lamps' off is not confirmed ({}); stopping the keep-alive so that the device's "
                                 "watchdog switches them off; Reset is refused until an off is confirmed",
                                 why.to_string());
  }
  unconfirmed_off_ = error(FaultStatus::DeviceFault, "off not confirmed: " + why.detail);
  keepalive_active_ = false;
  keepalive_timer_.cancel();
  schedule_off_check();
}

void ModbusLamps::schedule_off_check() {
  off_check_timer_.expires_after(std::chrono::milliseconds(2 * config_.watchdog_ms));
  off_check_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || !unconfirmed_off_) return;
    if (!link_.up()) return schedule_off_check();  // reconnected() switches off and confirms
    confirm_off(clock_.now() + std::chrono::milliseconds(config_.watchdog_ms), [this](Result<> r) {
      if (!unconfirmed_off_) return;
      if (r.ok()) {
        logging::get("lamps")->info("the lamps are off at the device (its watchdog); the alarm clears");
        unconfirmed_off_.reset();
        return;
      }
      unconfirmed_off_ = error(FaultStatus::DeviceFault, "off not confirmed: " + r.error().detail);
      schedule_off_check();
    });
  });
}

void ModbusLamps::on_deactivate(Deadline deadline, Completion<> done) {
  off(deadline, [this, deadline, done](Result<LampReadback> r) {
    if (!r.ok()) return done(r.error());
    keepalive_active_ = false;
    keepalive_timer_.cancel();
    write(config_.register_map.watchdog_ms, 0, deadline, [done](Result<> w) {
      if (!w.ok()) return done(w.error());
      done(Done{});
    });
  });
}

void ModbusLamps::on_make_safe(Deadline deadline, Completion<> done) {
  const auto switch_off = [this, deadline, done]() {
    off(deadline, [done](Result<LampReadback> r) { r.ok() ? done(Done{}) : done(r.error()); });
  };
  if (link_.up()) return switch_off();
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
