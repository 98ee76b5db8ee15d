#pragma once

// Exit codes of thermocelld and the tools, from sysexits(3) so that systemd units
// and scripts can tell a bad configuration from a crash.
namespace thermocell::exit_code {

inline constexpr int kOk = 0;
inline constexpr int kUsage = 64;     // EX_USAGE: bad command line
inline constexpr int kUnavailable = 69;  // EX_UNAVAILABLE: a device or simulator could not be set up
inline constexpr int kSoftware = 70;  // EX_SOFTWARE: an internal error
inline constexpr int kConfig = 78;    // EX_CONFIG: the configuration is invalid

}  // namespace thermocell::exit_code
