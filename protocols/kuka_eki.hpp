#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

// KUKA EthernetKRL (EKI) messages between thermocell and the KRL program of
// drivers/kuka/krc: XML over TCP, one root element per message (<Thermocell> from
// us, <Robot> from the robot). Pure: a framer cuts the TCP stream into messages
// (partial reads, several messages per read, oversize refused), codecs turn them
// into typed messages and back.
namespace thermocell::eki {

inline constexpr std::size_t kMaxMessageBytes = 16 * 1024;

struct Frame {
  double x = 0, y = 0, z = 0, a = 0, b = 0, c = 0;  // mm and degrees (KUKA X Y Z A B C)
};

// thermocell -> robot
struct MoveCommand {
  std::uint32_t sequence = 0;
  enum class Motion { Ptp, Lin } motion = Motion::Ptp;
  int base = 1;
  int tool = 0;
  double speed_pct = 30;
  Frame target;  // in the base frame
};
struct StopCommand {
  std::uint32_t sequence = 0;
};
struct StateQuery {
  std::uint32_t sequence = 0;
};
std::string encode(const MoveCommand& m);
std::string encode(const StopCommand& s);
std::string encode(const StateQuery& q);
using Command = std::variant<MoveCommand, StopCommand, StateQuery>;

// robot -> thermocell
struct Accepted {
  std::uint32_t sequence = 0;
};
struct InPosition {
  std::uint32_t sequence = 0;
  Frame actual;                 // $POS_ACT
  std::array<double, 6> axes{};  // $AXIS_ACT, degrees
};
struct RobotError {
  std::uint32_t sequence = 0;
  int code = 0;
  std::string text;
};
struct RobotState {
  enum class Mode { T1, T2, Aut, Ext } mode = Mode::T1;
  bool drives_on = false;
  bool program_running = false;
  bool emergency_stop = false;
};
using RobotMessage = std::variant<Accepted, InPosition, RobotError, RobotState>;
// The robot side's messages, as the KRL program sends them (the simulator uses these).
std::string encode(const Accepted& a);
std::string encode(const InPosition& p);
std::string encode(const RobotError& e);
std::string encode(const RobotState& s);

template <class Message>
struct DecodedAs {
  std::optional<Message> message;
  std::string error;  // what is wrong and where, when !message
};
using Decoded = DecodedAs<RobotMessage>;
Decoded decode_robot(std::string_view xml);
// thermocell's commands, as the KRL program reads them.
DecodedAs<Command> decode_command(std::string_view xml);

// Cuts a byte stream into complete <Root>...</Root> messages: <Robot> on our side,
// <Thermocell> on the robot's.
class Framer {
 public:
  explicit Framer(std::string_view root = "Robot");
  // Appends bytes; complete messages are returned in order. An error (oversize,
  // bytes that are no message) clears the buffer and is reported once.
  struct Output {
    std::vector<std::string> messages;
    std::string error;
  };
  Output feed(std::string_view bytes);
  std::size_t buffered() const { return buffer_.size(); }

 private:
  std::string open_;   // "<Root"
  std::string close_;  // "</Root>"
  std::string buffer_;
};

}  // namespace thermocell::eki
