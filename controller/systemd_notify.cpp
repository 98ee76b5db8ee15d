#include "controller/systemd_notify.hpp"

#include <systemd/sd-daemon.h>

namespace thermocell::controller {

SystemdNotifier::SystemdNotifier(boost::asio::io_context& io) : timer_(io) {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) interval_ = std::chrono::microseconds(usec);
}

void SystemdNotifier::ready(const std::string& status) { sd_notifyf(0, "READY=1\nSTATUS=%s", status.c_str()); }

void SystemdNotifier::status(const std::string& status) { sd_notifyf(0, "STATUS=%s", status.c_str()); }

void SystemdNotifier::stopping() {
  timer_.cancel();
  sd_notify(0, "STOPPING=1");
}

void SystemdNotifier::start_watchdog() {
  if (interval_.count() == 0) return;
  feed();
}

void SystemdNotifier::feed() {
  sd_notify(0, "WATCHDOG=1");
  timer_.expires_after(interval_ / 2);
  timer_.async_wait([this](const boost::system::error_code& ec) {
    if (!ec) feed();
  });
}

}  // namespace thermocell::controller
