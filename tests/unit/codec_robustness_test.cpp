// The wire codecs read whatever the network brings: random mutations of valid
// messages (bytes flipped, cut, duplicated, spliced) must be refused or read, never
// crash, hang or read out of bounds (the ASan build runs this too). Deterministic:
// a fixed seed, so a failure reproduces.
#include <catch2/catch.hpp>

#include <algorithm>
#include <random>
#include <string>

#include "protocols/kuka_eki.hpp"
#include "protocols/kuka_rsi.hpp"
#include "protocols/projector_dialect.hpp"

using namespace thermocell;

namespace {

std::string mutate(const std::string& input, std::mt19937& random) {
  std::string s = input;
  std::uniform_int_distribution<int> kind(0, 4), byte(0, 255);
  const int edits = 1 + static_cast<int>(random() % 4);
  for (int e = 0; e < edits && !s.empty(); ++e) {
    const std::size_t at = random() % s.size();
    switch (kind(random)) {
      case 0: s[at] = static_cast<char>(byte(random)); break;
      case 1: s.erase(at, 1 + random() % 8); break;
      case 2: s.insert(at, s.substr(random() % s.size(), 1 + random() % 16)); break;
      case 3: s.resize(at); break;
      default: s.insert(at, 1, "<>\"'=/ \0"[random() % 8]); break;
    }
  }
  return s;
}

}  // namespace

TEST_CASE("Codecs: random mutations of valid messages are refused or read, never a crash", "[robustness]") {
  std::mt19937 random(20261213);
  const std::string rob =
      "<Rob Type=\"ImFree\"><RIst X=\"1.0\" Y=\"2.0\" Z=\"3.0\" A=\"4.0\" B=\"5.0\" C=\"6.0\"/><AIPos A1=\"1\" A2=\"2\" "
      "A3=\"3\" A4=\"4\" A5=\"5\" A6=\"6\"/><Delay D=\"0\"/><IPOC>123456</IPOC></Rob>";
  const std::string sen = "<Sen Type=\"ImFree\"><RKorr X=\"0.1\" Y=\"0\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/><Stop>0</Stop>"
                          "<Digout>0</Digout><IPOC>123456</IPOC></Sen>";
  eki::InPosition in_position;
  in_position.sequence = 7;
  const std::string robot = eki::encode(in_position) + eki::encode(eki::RobotError{3, 1402, "limit"});
  eki::MoveCommand move;
  move.sequence = 9;
  const std::string command = eki::encode(move);

  int rob_read = 0, sen_read = 0, eki_read = 0, commands_read = 0;
  std::size_t max_buffered = 0;
  eki::Framer framer;
  eki::Framer command_framer("Thermocell");
  const projector::ReplyParser replies{projector::Dialect{}};
  for (int i = 0; i < 20000; ++i) {
    rsi::RobotPacket packet;
    if (rsi::parse_robot(mutate(rob, random), packet) == rsi::ParseError::None) ++rob_read;
    rsi::SensorPacket answer;
    if (rsi::parse_sensor(mutate(sen, random), answer) == rsi::ParseError::None) ++sen_read;
    for (const auto& m : framer.feed(mutate(robot, random)).messages) eki_read += eki::decode_robot(m).message ? 1 : 0;
    for (const auto& m : command_framer.feed(mutate(command, random)).messages) {
      commands_read += eki::decode_command(m).message ? 1 : 0;
    }
    (void)replies.parse(mutate("OK ALIGN 0.215", random));
    max_buffered = std::max(max_buffered, framer.buffered());
  }
  CHECK(max_buffered <= eki::kMaxMessageBytes + robot.size() * 2);  // garbage never piles up
  // Both outcomes occur: mutations that keep a message valid are read, the rest refused.
  CHECK(rob_read > 100);
  CHECK(rob_read < 20000);
  CHECK(sen_read > 100);
  CHECK(eki_read > 100);
  CHECK(commands_read > 100);
}
