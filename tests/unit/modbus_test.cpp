#include <catch2/catch.hpp>

#include <cmath>

#include "protocols/modbus.hpp"
#include "protocols/plc_registers.hpp"

using namespace thermocell::modbus;

TEST_CASE("Register values encode with scaling and word order, and decode back", "[modbus]") {
  // A thyristor controller's bus module: 4096 counts = 100 %.
  const Register power{100, ValueType::U16, 100.0 / 4096, 0};
  const Encoded half = encode(power, 50.0, WordOrder::HighFirst);
  REQUIRE(half.ok);
  CHECK(half.count == 1);
  CHECK(half.words[0] == 2048);
  CHECK(decode(power, half.words.data(), WordOrder::HighFirst) == Approx(50.0));
  CHECK(encode(power, 100.0 / 4096 * 1000.4, WordOrder::HighFirst).words[0] == 1000);  // rounds to the nearest count

  const Register frequency{200, ValueType::U32, 1e-6, 0};  // micro-hertz
  const Encoded f = encode(frequency, 0.05, WordOrder::HighFirst);
  REQUIRE(f.ok);
  CHECK(f.count == 2);
  CHECK(f.words[0] == 0);  // 50000 fits the low word
  CHECK(f.words[1] == 50000);
  const Encoded big = encode(frequency, 70.0, WordOrder::LowFirst);  // 70 000 000 = 0x042C1D80
  CHECK(big.words[0] == 0x1D80);
  CHECK(big.words[1] == 0x042C);
  CHECK(decode(frequency, big.words.data(), WordOrder::LowFirst) == Approx(70.0));

  const Register temperature{300, ValueType::S16, 0.1, 0};
  const Encoded cold = encode(temperature, -12.3, WordOrder::HighFirst);
  CHECK(cold.words[0] == static_cast<std::uint16_t>(-123));
  CHECK(decode(temperature, cold.words.data(), WordOrder::HighFirst) == Approx(-12.3));

  const Register amplitude{400, ValueType::F32, 1, 0};
  const Encoded a = encode(amplitude, 37.5, WordOrder::HighFirst);  // 37.5f = 0x42160000
  CHECK(a.words[0] == 0x4216);
  CHECK(a.words[1] == 0x0000);
  CHECK(decode(amplitude, a.words.data(), WordOrder::HighFirst) == 37.5);

  const Register offset_reg{500, ValueType::S32, 0.01, -100};
  const Encoded o = encode(offset_reg, -250.5, WordOrder::HighFirst);
  CHECK(decode(offset_reg, o.words.data(), WordOrder::HighFirst) == Approx(-250.5));
}

TEST_CASE("Out-of-range and non-finite values are refused with the register and range", "[modbus]") {
  const Register power{100, ValueType::U16, 100.0 / 4096, 0};
  const Encoded too_much = encode(power, 1700, WordOrder::HighFirst);
  CHECK_FALSE(too_much.ok);
  CHECK_THAT(too_much.error, Catch::StartsWith("value 1700 at register 100 (u16, scale 0.0244141) is outside [0, 1599"));
  CHECK_FALSE(encode(power, -1, WordOrder::HighFirst).ok);
  CHECK_FALSE(encode(power, std::nan(""), WordOrder::HighFirst).ok);
  CHECK(encode(power, std::nan(""), WordOrder::HighFirst).error == "value at register 100 is not a finite number");
  CHECK_FALSE(encode({1, ValueType::S16, 1, 0}, 40000, WordOrder::HighFirst).ok);
}

TEST_CASE("Exception codes have names", "[modbus]") {
  CHECK(to_string(ExceptionCode::IllegalDataAddress) == "illegal data address");
  CHECK(to_string(ExceptionCode::ServerDeviceFailure) == "server device failure");
  CHECK(to_string(static_cast<ExceptionCode>(99)) == "unknown");
}

TEST_CASE("PLC command and status blocks round-trip through their registers", "[modbus][plc]") {
  using namespace thermocell::plc;
  CommandBlock command;
  command.plc_heartbeat = 4711;
  command.command = thermocell::PackMlCommand::Start;
  command.sequence = 65535;
  command.unit_mode = UnitMode::Production;
  command.plan_number = 3;
  command.door_closed = true;
  command.safety_circuit_ok = false;
  const auto words = encode_command_block(command);
  CHECK(words[1] == 2);  // Start, the PackML CntrlCmd number
  CHECK(words[5] == 0x1);
  const CommandBlock back = decode_command_block(words);
  CHECK(back.plc_heartbeat == 4711);
  CHECK(back.command == thermocell::PackMlCommand::Start);
  CHECK(back.sequence == 65535);
  CHECK(back.unit_mode == UnitMode::Production);
  CHECK(back.plan_number == 3);
  CHECK(back.door_closed);
  CHECK_FALSE(back.safety_circuit_ok);

  StatusBlock status;
  status.heartbeat = 9;
  status.state = thermocell::PackMlState::Execute;
  status.acknowledged_sequence = 65535;
  status.command_result = CommandResult::BlockedByInterlock;
  status.current_field = 12;
  status.total_fields = 30;
  status.job_result = JobResult::DefectsFound;
  status.defect_count = 6;
  const auto out = encode_status_block(status);
  CHECK(out[1] == 6);  // Execute, the PackML StateCurrent number
  CHECK(out[3] == 3);
  const StatusBlock read = decode_status_block(out);
  CHECK(read.state == thermocell::PackMlState::Execute);
  CHECK(read.current_field == 12);
  CHECK(read.job_result == JobResult::DefectsFound);
  CHECK(read.defect_count == 6);
  CHECK(kStatusBlockStart >= kCommandBlockStart + kCommandBlockSize);
}
