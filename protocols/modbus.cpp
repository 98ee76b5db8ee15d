#include "protocols/modbus.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "core/enum_names.hpp"

namespace thermocell::modbus {

std::string_view to_string(WordOrder order) { return order == WordOrder::HighFirst ? "high_first" : "low_first"; }

constexpr std::string_view kValueTypeNames[] = {"u16", "s16", "u32", "s32", "f32"};

std::string_view to_string(ValueType type) {
  return name_at(kValueTypeNames, type);
}

std::size_t word_count(ValueType type) {
  return type == ValueType::U16 || type == ValueType::S16 ? 1 : 2;
}

namespace {

void put32(std::uint32_t raw, WordOrder order, Encoded& out) {
  const auto high = static_cast<std::uint16_t>(raw >> 16);
  const auto low = static_cast<std::uint16_t>(raw & 0xFFFF);
  out.words = order == WordOrder::HighFirst ? std::array<std::uint16_t, 2>{high, low} : std::array<std::uint16_t, 2>{low, high};
  out.count = 2;
}

std::uint32_t get32(const std::uint16_t* words, WordOrder order) {
  const std::uint32_t high = order == WordOrder::HighFirst ? words[0] : words[1];
  const std::uint32_t low = order == WordOrder::HighFirst ? words[1] : words[0];
  return (high << 16) | low;
}

}  // namespace

Encoded encode(const Register& reg, double value, WordOrder order) {
  Encoded out;
  const auto refuse = [&](double lo, double hi) {
    std::ostringstream why;
    why << "value " << value << " at register " << reg.address << " (" << to_string(reg.type) << ", scale " << reg.scale
        << ") is outside [" << lo * reg.scale + reg.offset << ", " << hi * reg.scale + reg.offset << "]";
    out.error = why.str();
    return out;
  };
  if (!std::isfinite(value) || reg.scale == 0) {
    out.error = "value at register " + std::to_string(reg.address) + " is not a finite number";
    return out;
  }
  const double raw = (value - reg.offset) / reg.scale;
  switch (reg.type) {
    case ValueType::U16: {
      const double r = std::round(raw);
      if (r < 0 || r > 65535) return refuse(0, 65535);
      out.words[0] = static_cast<std::uint16_t>(r);
      out.count = 1;
      break;
    }
    case ValueType::S16: {
      const double r = std::round(raw);
      if (r < -32768 || r > 32767) return refuse(-32768, 32767);
      out.words[0] = static_cast<std::uint16_t>(static_cast<std::int16_t>(r));
      out.count = 1;
      break;
    }
    case ValueType::U32: {
      const double r = std::round(raw);
      if (r < 0 || r > 4294967295.0) return refuse(0, 4294967295.0);
      put32(static_cast<std::uint32_t>(r), order, out);
      break;
    }
    case ValueType::S32: {
      const double r = std::round(raw);
      if (r < -2147483648.0 || r > 2147483647.0) return refuse(-2147483648.0, 2147483647.0);
      put32(static_cast<std::uint32_t>(static_cast<std::int32_t>(r)), order, out);
      break;
    }
    case ValueType::F32: {
      const auto f = static_cast<float>(raw);
      if (!std::isfinite(f)) return refuse(-std::numeric_limits<float>::max(), std::numeric_limits<float>::max());
      std::uint32_t bits = 0;
      std::memcpy(&bits, &f, 4);
      put32(bits, order, out);
      break;
    }
  }
  out.ok = true;
  return out;
}

double decode(const Register& reg, const std::uint16_t* words, WordOrder order) {
  double raw = 0;
  switch (reg.type) {
    case ValueType::U16: raw = words[0]; break;
    case ValueType::S16: raw = static_cast<std::int16_t>(words[0]); break;
    case ValueType::U32: raw = get32(words, order); break;
    case ValueType::S32: raw = static_cast<std::int32_t>(get32(words, order)); break;
    case ValueType::F32: {
      const std::uint32_t bits = get32(words, order);
      float f = 0;
      std::memcpy(&f, &bits, 4);
      raw = f;
      break;
    }
  }
  return raw * reg.scale + reg.offset;
}

std::string_view to_string(ExceptionCode code) {
  switch (code) {
    case ExceptionCode::IllegalFunction: return "illegal function";
    case ExceptionCode::IllegalDataAddress: return "illegal data address";
    case ExceptionCode::IllegalDataValue: return "illegal data value";
    case ExceptionCode::ServerDeviceFailure: return "server device failure";
    case ExceptionCode::Acknowledge: return "acknowledge";
    case ExceptionCode::ServerDeviceBusy: return "server device busy";
    case ExceptionCode::MemoryParityError: return "memory parity error";
    case ExceptionCode::GatewayPathUnavailable: return "gateway path unavailable";
    case ExceptionCode::GatewayTargetFailedToRespond: return "gateway target failed to respond";
  }
  return "unknown";
}

std::string encode_adu(const Adu& adu) {
  const std::size_t length = adu.pdu.size() + 1;
  std::string out;
  out.reserve(kMbapHeaderBytes + adu.pdu.size());
  out.push_back(static_cast<char>(adu.transaction >> 8));
  out.push_back(static_cast<char>(adu.transaction & 0xFF));
  out.push_back(0);
  out.push_back(0);
  out.push_back(static_cast<char>(length >> 8));
  out.push_back(static_cast<char>(length & 0xFF));
  out.push_back(static_cast<char>(adu.unit));
  out.append(adu.pdu.begin(), adu.pdu.end());
  return out;
}

AduFramer::Out AduFramer::feed(std::string_view bytes) {
  Out out;
  buffer_.append(bytes);
  const auto byte = [this](std::size_t i) { return static_cast<std::uint8_t>(buffer_[i]); };
  while (buffer_.size() >= kMbapHeaderBytes) {
    const std::uint16_t protocol = static_cast<std::uint16_t>(byte(2) << 8 | byte(3));
    const std::size_t length = static_cast<std::size_t>(byte(4) << 8 | byte(5));
    if (protocol != 0 || length < 2 || length > kMaxPduBytes + 1) {
      out.error = "an MBAP header with protocol id " + std::to_string(protocol) + " and length " + std::to_string(length) +
                  ": not Modbus TCP, or the stream is out of step";
      buffer_.clear();
      return out;
    }
    const std::size_t total = kMbapHeaderBytes - 1 + length;
    if (buffer_.size() < total) break;
    Adu adu;
    adu.transaction = static_cast<std::uint16_t>(byte(0) << 8 | byte(1));
    adu.unit = byte(6);
    adu.pdu.assign(buffer_.begin() + kMbapHeaderBytes, buffer_.begin() + static_cast<std::ptrdiff_t>(total));
    out.adus.push_back(std::move(adu));
    buffer_.erase(0, total);
  }
  return out;
}

}  // namespace thermocell::modbus
