#include <catch2/catch.hpp>

#include <cstdio>
#include <string>

#include "protocols/kuka_rsi.hpp"

using namespace thermocell::rsi;

namespace {

const std::string kPacket =
    "<Rob Type=\"KUKA\">\n"
    "  <RIst X=\"1200.5\" Y=\"-35.25\" Z=\"980.0\" A=\"179.9\" B=\"-0.5\" C=\"-179.75\"/>\n"
    "  <RSol X=\"1200.0\" Y=\"-35.0\" Z=\"980.0\" A=\"180.0\" B=\"0.0\" C=\"-180.0\"/>\n"
    "  <AIPos A1=\"10.0\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"45.0\" A6=\"-30.5\"/>\n"
    "  <ASPos A1=\"10.0\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"45.0\" A6=\"-30.0\"/>\n"
    "  <Delay D=\"2\"/>\n"
    "  <Digin>5</Digin>\n"
    "  <IPOC>4208453180</IPOC>\n"
    "</Rob>";

}  // namespace

TEST_CASE("RSI: the robot's packet is read, in any element order and either Type spelling", "[rsi]") {
  RobotPacket p;
  REQUIRE(parse_robot(kPacket, p) == ParseError::None);
  CHECK(std::string(p.type.data()) == "KUKA");
  CHECK(p.has_actual);
  CHECK(p.actual.x == 1200.5);
  CHECK(p.actual.c == -179.75);
  CHECK(p.commanded.a == 180.0);
  CHECK(p.axes_actual[5] == -30.5);
  CHECK(p.delay == 2);
  CHECK(p.digital_in == 5);
  CHECK(p.ipoc == 4208453180u);

  const std::string reordered =
      "<Rob TYPE='KUKA'><IPOC>17</IPOC><RIst C=\"3\" B=\"2\" A=\"1\" Z=\"0\" Y=\"0\" X=\"0\"/></Rob>";
  REQUIRE(parse_robot(reordered, p) == ParseError::None);
  CHECK(std::string(p.type.data()) == "KUKA");
  CHECK(p.ipoc == 17);
  CHECK(p.actual.a == 1);
  CHECK_FALSE(p.has_commanded);  // optional elements may be missing
  CHECK_FALSE(p.has_delay);
}

TEST_CASE("RSI: hostile packets are refused with the reason", "[rsi]") {
  RobotPacket p;
  CHECK(parse_robot(kPacket.substr(0, kPacket.size() / 2), p) == ParseError::Truncated);
  CHECK(parse_robot(std::string(5000, ' '), p) == ParseError::TooLarge);
  CHECK(parse_robot("<Sen Type=\"x\"></Sen>", p) == ParseError::NotRob);
  CHECK(parse_robot("<Rob Type=\"KUKA\"><RIst X=\"1\"/></Rob>", p) == ParseError::MissingIpoc);
  CHECK(parse_robot("<Rob><IPOC>12a</IPOC></Rob>", p) == ParseError::BadNumber);
  CHECK(parse_robot("<Rob><RIst X=\"nan\"/><IPOC>1</IPOC></Rob>", p) == ParseError::NotFinite);
  CHECK(parse_robot("<Rob><RIst X=\"fast\"/><IPOC>1</IPOC></Rob>", p) == ParseError::BadNumber);
  CHECK(parse_robot("<Rob><IPOC>1</IPOC><IPOC>2</IPOC></Rob>", p) == ParseError::Duplicate);
  CHECK(parse_robot("<Rob><IPOC>1</IPOX></Rob>", p) == ParseError::Truncated);
  CHECK(parse_robot("", p) == ParseError::NotRob);
  CHECK(to_string(ParseError::Duplicate) == "an element appears twice");
}

TEST_CASE("RSI: the answer echoes the IPOC and carries the correction", "[rsi]") {
  char buffer[512];
  SensorReply reply;
  reply.type = "ImFree";
  reply.ipoc = 4208453180u;
  std::size_t n = write_sensor(reply, buffer, sizeof(buffer));
  CHECK(std::string(buffer, n) ==
        "<Sen Type=\"ImFree\"><Stop>0</Stop><Digout>0</Digout><IPOC>4208453180</IPOC></Sen>");
  reply.correction = SensorReply::Correction::CartesianRKorr;
  reply.cartesian = {0.1, -0.2, 0, 0, 0, 0.05};
  reply.stop = true;
  n = write_sensor(reply, buffer, sizeof(buffer));
  CHECK(std::string(buffer, n) ==
        "<Sen Type=\"ImFree\"><RKorr X=\"0.1000\" Y=\"-0.2000\" Z=\"0.0000\" A=\"0.0000\" B=\"0.0000\" C=\"0.0500\"/>"
        "<Stop>1</Stop><Digout>0</Digout><IPOC>4208453180</IPOC></Sen>");
  CHECK(write_sensor(reply, buffer, 40) == 0);  // does not fit: nothing half-written is reported as sent
}

TEST_CASE("RSI: the robot's side writes <Rob> and reads <Sen>, round trip", "[rsi]") {
  RobotPacket sent;
  std::snprintf(sent.type.data(), sent.type.size(), "%s", "ImFree");
  sent.actual = {1200.5, -35.25, 980, 179.9, -0.5, -179.75};
  sent.has_actual = true;
  sent.axes_actual = {10, -90, 90, 0, 45, -30.5};
  sent.has_axes_actual = true;
  sent.delay = 3;
  sent.has_delay = true;
  sent.ipoc = 123456;
  char buffer[1024];
  const std::size_t n = write_robot(sent, buffer, sizeof(buffer));
  REQUIRE(n > 0);
  RobotPacket read;
  REQUIRE(parse_robot(std::string_view(buffer, n), read) == ParseError::None);
  CHECK(std::string(read.type.data()) == "ImFree");
  CHECK(read.actual.c == -179.75);
  CHECK(read.axes_actual[5] == -30.5);
  CHECK_FALSE(read.has_commanded);
  CHECK(read.delay == 3);
  CHECK(read.ipoc == 123456);
  CHECK(write_robot(sent, buffer, 60) == 0);

  SensorReply reply;
  reply.type = "ImFree";
  reply.correction = SensorReply::Correction::AxesAKorr;
  reply.axes = {0.01, 0, 0, 0, 0, -0.02};
  reply.stop = true;
  reply.digital_out = 6;
  reply.ipoc = 123456;
  const std::size_t m = write_sensor(reply, buffer, sizeof(buffer));
  SensorPacket answer;
  REQUIRE(parse_sensor(std::string_view(buffer, m), answer) == ParseError::None);
  CHECK(std::string(answer.type.data()) == "ImFree");
  CHECK(answer.has_axes);
  CHECK_FALSE(answer.has_cartesian);
  CHECK(answer.axes[5] == -0.02);
  CHECK(answer.stop);
  CHECK(answer.digital_out == 6);
  CHECK(answer.ipoc == 123456);

  CHECK(parse_sensor("<Sen Type=\"x\"><Stop>1</Stop></Sen>", answer) == ParseError::MissingIpoc);
  CHECK(parse_sensor("<Sen><Stop>1</Stop><Stop>0</Stop><IPOC>1</IPOC></Sen>", answer) == ParseError::Duplicate);
  CHECK(parse_sensor("<Rob><IPOC>1</IPOC></Rob>", answer) == ParseError::NotRob);
  CHECK(parse_sensor("<Sen><RKorr X=\"inf\"/><IPOC>1</IPOC></Sen>", answer) == ParseError::NotFinite);
}
