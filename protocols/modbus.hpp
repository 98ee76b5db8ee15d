#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

// Modbus register values as a register map describes them: address, type,
// scaling and 32-bit word order, encoded to and decoded from 16-bit registers.
// Pure: no sockets.
namespace thermocell::modbus {

// Modbus Application Protocol Specification V1.1b3, 6.3 and 6.12.
inline constexpr int kMaxReadRegisters = 125;
inline constexpr int kMaxWriteRegisters = 123;

// Modbus itself sends 16-bit registers big-endian; a 32-bit value spans two
// registers whose order the device chooses.
enum class WordOrder { HighFirst, LowFirst };
enum class ValueType { U16, S16, U32, S32, F32 };
std::string_view to_string(WordOrder order);
std::string_view to_string(ValueType type);
std::size_t word_count(ValueType type);

// engineering value = raw * scale + offset
struct Register {
  std::uint16_t address = 0;
  ValueType type = ValueType::U16;
  double scale = 1;
  double offset = 0;
};

struct Encoded {
  bool ok = false;
  std::string error;  // the value and the range it left, when !ok
  std::array<std::uint16_t, 2> words{};
  std::size_t count = 0;
};

// Rounds to the nearest raw count; refuses values outside the type's range or not finite.
Encoded encode(const Register& reg, double value, WordOrder order);
double decode(const Register& reg, const std::uint16_t* words, WordOrder order);

// Modbus exception codes (specification, 7), as a device answers a bad request.
enum class ExceptionCode : std::uint8_t {
  IllegalFunction = 1,
  IllegalDataAddress = 2,
  IllegalDataValue = 3,
  ServerDeviceFailure = 4,
  Acknowledge = 5,
  ServerDeviceBusy = 6,
  MemoryParityError = 8,
  GatewayPathUnavailable = 10,
  GatewayTargetFailedToRespond = 11,
};
std::string_view to_string(ExceptionCode code);

// Modbus TCP application data unit (Modbus Messaging on TCP/IP Implementation
// Guide V1.0b, 3.1.3): the MBAP header (transaction id, protocol id 0, length of
// unit id + PDU, unit id), then the PDU (function code and data).
inline constexpr std::size_t kMbapHeaderBytes = 7;
inline constexpr std::size_t kMaxPduBytes = 253;  // specification 4.1
struct Adu {
  std::uint16_t transaction = 0;
  std::uint8_t unit = 0;
  std::vector<std::uint8_t> pdu;
};
std::string encode_adu(const Adu& adu);

// Cuts a byte stream into ADUs. A header that no Modbus peer sends (protocol id
// not 0, a length of 0 or above the largest PDU) is an error: a stream out of step
// cannot be resynchronised, the link must be dropped. Holds at most one ADU.
class AduFramer {
 public:
  struct Out {
    std::vector<Adu> adus;
    std::string error;  // set once the stream is out of step; nothing more is framed
  };
  Out feed(std::string_view bytes);
  void reset() { buffer_.clear(); }
  std::size_t buffered() const { return buffer_.size(); }  // bytes of an ADU not yet complete

 private:
  std::string buffer_;
};

}  // namespace thermocell::modbus
