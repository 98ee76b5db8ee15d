#pragma once

#include <boost/asio/io_context.hpp>

#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "core/asio_clock.hpp"
#include "config/cell.hpp"
#include "drivers/lamps.hpp"
#include "drivers/link/request_queue.hpp"
#include "drivers/link/tcp_link.hpp"
#include "protocols/modbus.hpp"

// The lamp power controller over Modbus TCP (protocols/modbus.hpp frames the
// ADUs) on the cell's TCP link (drivers/link), on the Asio event loop, so a request
// never blocks the loop. One request is in flight at a time, each with its deadline
// and its own transaction id, so that a late answer cannot pass for the next one.
namespace thermocell::drivers {

// Lives on one event loop: call it from the loop's thread, and destroy it only
// after that loop has stopped.
class ModbusLamps final : public Lamps {
 public:
  ModbusLamps(boost::asio::io_context& io, config::LampsConfig config, const Clock& clock);
  ~ModbusLamps() override;

  std::string_view name() const override { return "lamps"; }

  void start(const ExcitationCommand& command, Deadline deadline, Completion<ExcitationStarted> done) override;
  void off(Deadline deadline, Completion<LampReadback> done) override;
  LampReadback last_readback() const override { return readback_; }
  std::optional<Fault> unconfirmed_off() const override { return unconfirmed_off_; }

  // Setpoints sent since start (setpoint profile), for the record.
  std::uint64_t setpoints_sent() const { return setpoints_sent_; }
  // Setpoints skipped because the one before was still in flight when they were due.
  std::uint64_t setpoints_late() const { return setpoints_late_; }
  // More skipped in a row end the run: the device would hold one value too long.
  static constexpr int kMaxLateSetpointsInARow = 5;
  // Reconnections after a dropped link (each leaves the lamps off and the driver Inactive).
  std::uint64_t reconnects() const { return reconnects_; }

  // Answers whose transaction id matched no request in flight (late, after a timeout).
  std::uint64_t stale_answers() const { return stale_answers_; }

  // The fewest setpoints per excitation period the setpoint profile streams.
  static constexpr double kMinSetpointsPerPeriod = 50;

 protected:
  // Connects and switches the lamps off at once: a crash may have left them on.
  void on_configure(Deadline deadline, Completion<> done) override;
  // Arms the device's communication watchdog and starts the keep-alive poll.
  void on_activate(Deadline deadline, Completion<> done) override;
  void on_deactivate(Deadline deadline, Completion<> done) override;
  void on_make_safe(Deadline deadline, Completion<> done) override;

 private:
  struct Transaction {
    std::vector<std::uint8_t> pdu;  // function code and data, without unit id
    std::function<void(Result<std::vector<std::uint16_t>>)> done;  // registers read (FC 3), empty for writes
    void fail(const Fault& e) { done(e); }
  };

  void write(const modbus::Register& reg, double value, Deadline deadline, std::function<void(Result<>)> done);
  void read_registers(std::uint16_t address, std::uint16_t count, Deadline deadline,
                      std::function<void(Result<std::vector<std::uint16_t>>)> done);
  Result<> send(std::uint16_t transaction, const Transaction& t);
  void on_data(std::string_view bytes);
  Result<std::vector<std::uint16_t>> decode_answer(const Transaction& t, const std::vector<std::uint8_t>& rsp) const;
  void reconnected();
  void link_failed(FaultStatus status, const std::string& detail);
  void poll_status(Deadline deadline, std::function<void(Result<LampReadback>)> done);
  void schedule_keepalive();
  void check_excitation_running(Deadline deadline, std::function<void()> then);
  void schedule_setpoint();
  void arm_max_on_time();
  void confirm_off(Deadline deadline, std::function<void(Result<>)> done);
  void off_not_confirmed(const Fault& why);
  void schedule_off_check();
  void fault(const Fault& error);
  Fault error(FaultStatus status, std::string detail) const { return {FaultSource::Lamps, status, std::move(detail)}; }

  config::LampsConfig config_;
  const Clock& clock_;
  TcpLink link_;
  modbus::AduFramer framer_;
  // Each request its own Modbus transaction id (the queue's id, 16 bits of it): a
  // late answer to an earlier, timed-out request cannot pass for this one.
  RequestQueue<Transaction> queue_;
  std::uint64_t stale_answers_ = 0;
  bool keepalive_active_ = false;
  AsioTimer keepalive_timer_;
  AsioTimer setpoint_timer_;
  AsioTimer max_on_timer_;  // ends a run at its maximum on-time, in both profiles
  AsioTimer off_check_timer_;
  std::optional<Fault> unconfirmed_off_;
  std::uint64_t generation_ = 0;  // bumped when the link drops: stale timer callbacks see it and stop
  Clock::time_point sent_at_;     // of the request in flight
  Clock::duration longest_silence_{};  // between two telegrams during the run
  Clock::duration min_round_trip_ = Clock::duration::max();

  // Excitation.
  bool exciting_ = false;
  ExcitationCommand command_;
  Clock::time_point phase_reference_;
  Clock::time_point next_setpoint_;
  Clock::time_point excitation_deadline_;
  std::uint64_t setpoints_sent_ = 0;
  std::uint64_t setpoints_late_ = 0;
  int late_in_a_row_ = 0;
  std::uint64_t reconnects_ = 0;
  LampReadback readback_;
};

}  // namespace thermocell::drivers
