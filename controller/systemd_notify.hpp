#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include <chrono>
#include <string>

// systemd's notification protocol (sd_notify, Type=notify): READY=1 once the daemon
// serves, STATUS= lines, STOPPING=1 on shutdown, and WATCHDOG=1 at half the
// WatchdogSec interval. The watchdog is fed by a timer on the event loop, so a loop
// that hangs stops feeding it and systemd restarts the daemon. Without systemd
// (no NOTIFY_SOCKET) every call does nothing.
namespace thermocell::controller {

class SystemdNotifier {
 public:
  explicit SystemdNotifier(boost::asio::io_context& io);

  void ready(const std::string& status);
  void status(const std::string& status);
  void stopping();
  // Starts feeding the watchdog if systemd asked for one (WATCHDOG_USEC).
  void start_watchdog();
  std::chrono::microseconds watchdog_interval() const { return interval_; }

 private:
  void feed();

  boost::asio::steady_timer timer_;
  std::chrono::microseconds interval_{0};
};

}  // namespace thermocell::controller
