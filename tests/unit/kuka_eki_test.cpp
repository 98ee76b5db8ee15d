#include <catch2/catch.hpp>

#include <string>

#include "protocols/kuka_eki.hpp"

using namespace thermocell::eki;

TEST_CASE("EKI: thermocell's commands are one <Thermocell> element each", "[eki]") {
  MoveCommand move;
  move.sequence = 12;
  move.motion = MoveCommand::Motion::Lin;
  move.base = 1;
  move.tool = 2;
  move.speed_pct = 25;
  move.target = {1200.5, -35.25, 980, 179.9, -0.5, -179.75};
  const std::string xml = encode(move);
  CHECK(xml ==
        "<Thermocell><Move Seq=\"12\" Type=\"LIN\" Base=\"1\" Tool=\"2\" Vel=\"25.0000\"><Target X=\"1200.5000\" "
        "Y=\"-35.2500\" Z=\"980.0000\" A=\"179.9000\" B=\"-0.5000\" C=\"-179.7500\"/></Move></Thermocell>");
  CHECK(encode(StopCommand{13}) == "<Thermocell><Stop Seq=\"13\"/></Thermocell>");
  CHECK(encode(StateQuery{14}) == "<Thermocell><State Seq=\"14\"/></Thermocell>");
}

TEST_CASE("EKI: the robot's answers decode to typed messages", "[eki]") {
  auto d = decode_robot("<Robot><Accepted Seq=\"12\"/></Robot>");
  REQUIRE(d.message);
  CHECK(std::get<Accepted>(*d.message).sequence == 12);

  d = decode_robot(
      "<Robot><InPosition Seq=\"12\"><Pos X=\"1200.4\" Y=\"-35.3\" Z=\"980.1\" A=\"179.9\" B=\"-0.5\" C=\"-179.7\"/>"
      "<Axis A1=\"10\" A2=\"-90\" A3=\"90\" A4=\"0\" A5=\"45\" A6=\"-30.5\"/></InPosition></Robot>");
  REQUIRE(d.message);
  const auto& p = std::get<InPosition>(*d.message);
  CHECK(p.sequence == 12);
  CHECK(p.actual.x == 1200.4);
  CHECK(p.axes[5] == -30.5);

  d = decode_robot("<Robot><Error Seq=\"12\" Code=\"1402\">Software limit switch A3</Error></Robot>");
  REQUIRE(d.message);
  CHECK(std::get<RobotError>(*d.message).code == 1402);
  CHECK(std::get<RobotError>(*d.message).text == "Software limit switch A3");

  d = decode_robot("<Robot><State Mode=\"AUT\" Drives=\"1\" Program=\"RUNNING\" EStop=\"0\"/></Robot>");
  REQUIRE(d.message);
  const auto& s = std::get<RobotState>(*d.message);
  CHECK(s.mode == RobotState::Mode::Aut);
  CHECK(s.drives_on);
  CHECK(s.program_running);
  CHECK_FALSE(s.emergency_stop);
}

TEST_CASE("EKI: hostile answers are refused and say why", "[eki]") {
  CHECK(decode_robot("<Robot><Accepted Seq=\"12\"></Robot>").error.rfind("malformed XML at byte", 0) == 0);
  CHECK(decode_robot("<Rob><Accepted Seq=\"1\"/></Rob>").error == "expected a <Robot> message, got <Rob>");
  CHECK(decode_robot("<Robot><Accepted Seq=\"x\"/></Robot>").error == "<Accepted> Seq=\"x\" is not a finite number");
  CHECK(decode_robot("<Robot><Accepted/></Robot>").error == "<Accepted> lacks attribute Seq");
  CHECK(decode_robot("<Robot><InPosition Seq=\"1\"><Pos X=\"nan\" Y=\"0\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/><Axis/></InPosition></Robot>")
            .error == "<Pos> X=\"nan\" is not a finite number");
  CHECK(decode_robot("<Robot><Accepted Seq=\"1\" Seq=\"2\"/></Robot>").error == "<Accepted> has attribute Seq twice");
  CHECK(decode_robot("<Robot><Accepted Seq=\"1\"/><Accepted Seq=\"2\"/></Robot>").error ==
        "a <Robot> message holds exactly one element");
  CHECK(decode_robot("<Robot><State Mode=\"XYZ\" Drives=\"1\" EStop=\"0\"/></Robot>").error ==
        "<State> Mode=\"XYZ\" is not T1, T2, AUT or EXT");
  CHECK(decode_robot("<Robot><Dance/></Robot>").error == "unknown robot message <Dance>");
}

TEST_CASE("EKI: the framer cuts the stream at message ends", "[eki]") {
  Framer framer;
  const std::string a = "<Robot><Accepted Seq=\"1\"/></Robot>";
  const std::string b = "<Robot><Accepted Seq=\"2\"/></Robot>";
  // A partial read, then the rest with a second message in the same read.
  auto out = framer.feed(a.substr(0, 10));
  CHECK(out.messages.empty());
  CHECK(framer.buffered() == 10);
  out = framer.feed(a.substr(10) + "\r\n" + b);
  REQUIRE(out.messages.size() == 2);
  CHECK(out.messages[0] == a);
  CHECK(out.messages[1] == b);
  CHECK(out.error.empty());
  CHECK(framer.buffered() == 0);
  // Garbage before a message is reported and skipped.
  out = framer.feed("garbage" + a);
  CHECK_THAT(out.error, Catch::StartsWith("bytes before a <Robot> message"));
  REQUIRE(out.messages.size() == 1);
  // An endless message is refused rather than buffered without bound.
  out = framer.feed("<Robot>" + std::string(kMaxMessageBytes + 10, 'x'));
  CHECK(out.error == "a message longer than 16384 bytes");
  CHECK(framer.buffered() == 0);
}

TEST_CASE("EKI: the robot side reads our commands and writes its answers, round trip", "[eki]") {
  MoveCommand move;
  move.sequence = 7;
  move.motion = MoveCommand::Motion::Lin;
  move.base = 3;
  move.tool = 4;
  move.speed_pct = 12.5;
  move.target = {1, 2, 3, 4, 5, 6};
  auto c = decode_command(encode(move));
  REQUIRE(c.message);
  const auto& m = std::get<MoveCommand>(*c.message);
  CHECK(m.sequence == 7);
  CHECK(m.motion == MoveCommand::Motion::Lin);
  CHECK(m.base == 3);
  CHECK(m.tool == 4);
  CHECK(m.speed_pct == 12.5);
  CHECK(m.target.c == 6);
  c = decode_command(encode(StopCommand{8}));
  REQUIRE(c.message);
  CHECK(std::get<StopCommand>(*c.message).sequence == 8);
  CHECK(decode_command("<Thermocell><Move Seq=\"1\" Type=\"CIRC\" Base=\"1\" Tool=\"0\" Vel=\"10\"/></Thermocell>").error ==
        "<Move> Type=\"CIRC\" is not PTP or LIN");
  CHECK(decode_command("<Thermocell><Move Seq=\"1\" Type=\"PTP\" Base=\"1\" Tool=\"0\" Vel=\"10\"/></Thermocell>").error ==
        "<Move> needs <Target>");
  CHECK(decode_command("<Thermocell><Move Seq=\"1\" Type=\"PTP\" Base=\"1\" Tool=\"0\" Vel=\"150\"><Target X=\"0\" "
                       "Y=\"0\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/></Move></Thermocell>")
            .error == "<Move> Vel must be in (0, 100] %");
  CHECK(decode_command("<Robot><Stop Seq=\"1\"/></Robot>").error == "expected a <Thermocell> message, got <Robot>");

  InPosition p;
  p.sequence = 7;
  p.actual = {1200.4, -35.3, 980.1, 179.9, -0.5, -179.7};
  p.axes = {10, -90, 90, 0, 45, -30.5};
  auto r = decode_robot(encode(p));
  REQUIRE(r.message);
  CHECK(std::get<InPosition>(*r.message).actual.x == 1200.4);
  CHECK(std::get<InPosition>(*r.message).axes[5] == -30.5);
  r = decode_robot(encode(RobotError{7, 1402, "Software limit switch A3 & <more>"}));
  REQUIRE(r.message);
  CHECK(std::get<RobotError>(*r.message).text == "Software limit switch A3 & <more>");
  RobotState s;
  s.mode = RobotState::Mode::Ext;
  s.drives_on = true;
  s.program_running = true;
  s.emergency_stop = true;
  r = decode_robot(encode(s));
  REQUIRE(r.message);
  CHECK(std::get<RobotState>(*r.message).mode == RobotState::Mode::Ext);
  CHECK(std::get<RobotState>(*r.message).emergency_stop);
  CHECK(decode_robot(encode(Accepted{9})).message);

  Framer robot_side("Thermocell");
  const auto out = robot_side.feed(encode(StopCommand{1}) + encode(StateQuery{2}));
  CHECK(out.messages.size() == 2);
  CHECK(out.error.empty());
}
