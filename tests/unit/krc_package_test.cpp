// The robot-side package (drivers/kuka/krc) and the codecs must agree: every path
// the EKI channel reads exists in the messages thermocell writes, every path it
// sends is one thermocell reads, and the RSI configuration answers in the shape
// write_sensor produces.
#include <catch2/catch.hpp>

#include <pugixml.hpp>

#include <set>
#include <string>

#include "protocols/kuka_eki.hpp"
#include "protocols/kuka_rsi.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;

namespace {

const std::string kKrc = "drivers/kuka/krc/Config/User/Common/";

pugi::xml_document load(const std::string& relative) {
  pugi::xml_document doc;
  const auto path = test::source_dir() / relative;
  const pugi::xml_parse_result r = doc.load_file(path.c_str());
  INFO(path.string() << ": " << r.description());
  REQUIRE(r);
  return doc;
}

// Does `path` (EKI syntax "A/B/@attr" or "A/B") name something in `xml`?
bool has_path(const std::string& xml, const std::string& path) {
  pugi::xml_document doc;
  REQUIRE(doc.load_string(xml.c_str()));
  pugi::xml_node node = doc;
  std::size_t start = 0;
  while (start < path.size()) {
    const std::size_t slash = path.find('/', start);
    const std::string part = path.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (part.front() == '@') return static_cast<bool>(node.attribute(part.c_str() + 1));
    node = node.child(part.c_str());
    if (!node) return false;
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return true;
}

}  // namespace

TEST_CASE("KRC package: the EKI channel reads what thermocell sends and sends what it reads", "[krc]") {
  const pugi::xml_document eki = load(kKrc + "EthernetKRL/thermocell.xml");
  const pugi::xml_node root = eki.child("ETHERNETKRL");
  REQUIRE(root);
  CHECK(std::string(root.child("CONFIGURATION").child("INTERNAL").child_value("PORT")) == "54600");

  eki::MoveCommand move;
  const std::string commands[] = {eki::encode(move), eki::encode(eki::StopCommand{1}), eki::encode(eki::StateQuery{2})};
  int received = 0;
  for (pugi::xml_node e : root.child("RECEIVE").child("XML").children("ELEMENT")) {
    const std::string tag = e.attribute("Tag").value();
    bool found = false;
    for (const auto& c : commands) found = found || has_path(c, tag);
    INFO("RECEIVE Tag " << tag);
    CHECK(found);
    ++received;
  }
  CHECK(received == 16);

  eki::InPosition in_position;
  const std::string answers[] = {eki::encode(eki::Accepted{1}), eki::encode(in_position),
                                 eki::encode(eki::RobotError{1, 2, "x"}), eki::encode(eki::RobotState{})};
  std::set<std::string> sent;
  for (pugi::xml_node e : root.child("SEND").child("XML").children("ELEMENT")) {
    const std::string tag = e.attribute("Tag").value();
    sent.insert(tag);
    bool found = false;
    for (const auto& a : answers) found = found || has_path(a, tag);
    INFO("SEND Tag " << tag);
    CHECK(found);
  }
  // And every attribute thermocell needs is sent.
  for (const char* needed : {"Robot/Accepted/@Seq", "Robot/InPosition/@Seq", "Robot/InPosition/Pos/@C",
                             "Robot/InPosition/Axis/@A6", "Robot/Error/@Code", "Robot/State/@Mode", "Robot/State/@EStop"}) {
    INFO(needed);
    CHECK(sent.count(needed) == 1);
  }
}

TEST_CASE("KRC package: the RSI configuration matches the sensor type and the answer's elements", "[krc]") {
  const pugi::xml_document rsi_doc = load(kKrc + "SensorInterface/thermocell_rsi_ethernet.xml");
  const pugi::xml_node root = rsi_doc.child("ROOT");
  CHECK(std::string(root.child("CONFIG").child_value("SENTYPE")) == "ImFree");
  CHECK(std::string(root.child("CONFIG").child_value("ONLYSEND")) == "FALSE");

  rsi::SensorReply reply;
  reply.type = "ImFree";
  reply.correction = rsi::SensorReply::Correction::CartesianRKorr;
  char buffer[512];
  const std::size_t n = rsi::write_sensor(reply, buffer, sizeof(buffer));
  const std::string answer(buffer, n);
  int elements = 0;
  for (pugi::xml_node e : root.child("RECEIVE").child("ELEMENTS").children("ELEMENT")) {
    std::string tag = e.attribute("TAG").value();
    // "RKorr.X" is attribute X of <RKorr>.
    const auto dot = tag.find('.');
    const std::string path = dot == std::string::npos ? "Sen/" + tag : "Sen/" + tag.substr(0, dot) + "/@" + tag.substr(dot + 1);
    INFO("RECEIVE TAG " << tag);
    CHECK(has_path(answer, path));
    ++elements;
  }
  CHECK(elements == 8);
  std::set<std::string> sent;
  for (pugi::xml_node e : root.child("SEND").child("ELEMENTS").children("ELEMENT")) sent.insert(e.attribute("TAG").value());
  for (const char* needed : {"DEF_RIst", "DEF_AIPos", "DEF_Delay"}) CHECK(sent.count(needed) == 1);
}
