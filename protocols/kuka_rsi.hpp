#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

// KUKA RSI over UDP (RSI 3.x Ethernet object): the robot's <Rob> packet every 4 or
// 12 ms and thermocell's <Sen> answer echoing the IPOC. Pure and allocation-free,
// since both run in the RSI loop: parsing reads the datagram in place, writing
// fills a caller's buffer.
namespace thermocell::rsi {

inline constexpr std::size_t kMaxPacketBytes = 4096;  // a datagram larger than this is refused

struct Cartesian {
  double x = 0, y = 0, z = 0, a = 0, b = 0, c = 0;  // mm and degrees, as the KRC sends them
};
using Axes = std::array<double, 6>;  // A1-A6, degrees

struct RobotPacket {
  std::array<char, 32> type{};  // the robot's Type (or TYPE) attribute, NUL-terminated
  Cartesian actual;             // RIst
  bool has_actual = false;
  Cartesian commanded;          // RSol
  bool has_commanded = false;
  Axes axes_actual{};           // AIPos
  bool has_axes_actual = false;
  Axes axes_commanded{};        // ASPos
  bool has_axes_commanded = false;
  std::int64_t delay = 0;       // Delay D: late answers the robot counted
  bool has_delay = false;
  std::uint64_t digital_in = 0;  // Digin
  bool has_digital_in = false;
  std::uint64_t ipoc = 0;        // required
};

// NotRob: the root element is not the expected one (<Rob>, or <Sen> for parse_sensor).
enum class ParseError { None, TooLarge, NotRob, Truncated, MissingIpoc, BadNumber, NotFinite, Duplicate };
std::string_view to_string(ParseError error);

// Elements may come in any order; optional ones may be missing; the Type attribute
// may be spelt Type or TYPE. Unknown elements are skipped.
ParseError parse_robot(std::string_view datagram, RobotPacket& packet);

struct SensorReply {
  std::string_view type;  // must match the Type of the robot's RSI configuration
  enum class Correction { None, CartesianRKorr, AxesAKorr } correction = Correction::None;
  Cartesian cartesian;    // RKorr, mm and degrees
  Axes axes{};            // AKorr, degrees
  bool stop = false;      // asks the robot's RSI to stop
  std::uint64_t digital_out = 0;
  std::uint64_t ipoc = 0;  // echoed from the packet being answered
};

// Writes the <Sen> datagram into `buffer`; returns its length, or 0 when it does not fit.
std::size_t write_sensor(const SensorReply& reply, char* buffer, std::size_t capacity);

// The robot's side, for the simulator and for tests: a <Sen> answer as the KRC reads
// it, and the <Rob> packet as the KRC writes it (only the elements marked present).
struct SensorPacket {
  std::array<char, 32> type{};
  Cartesian cartesian;  // RKorr
  bool has_cartesian = false;
  Axes axes{};          // AKorr
  bool has_axes = false;
  bool stop = false;
  std::uint64_t digital_out = 0;
  std::uint64_t ipoc = 0;  // required
};
ParseError parse_sensor(std::string_view datagram, SensorPacket& packet);
std::size_t write_robot(const RobotPacket& packet, char* buffer, std::size_t capacity);

}  // namespace thermocell::rsi
