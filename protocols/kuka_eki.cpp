#include "protocols/kuka_eki.hpp"

#include <charconv>
#include <cmath>
#include <pugixml.hpp>
#include <sstream>

namespace thermocell::eki {
namespace {

// Four decimals: 0.1 um and 0.0001 deg, finer than the robot resolves, and short
// enough for the KRL side's REAL parsing.
void put_fixed(pugi::xml_node node, const char* name, double value) {
  char text[32];
  const auto [end, ec] = std::to_chars(text, text + sizeof(text) - 1, value, std::chars_format::fixed, 4);
  *(ec == std::errc() ? end : text) = '\0';
  node.append_attribute(name) = text;
}

void put_frame(pugi::xml_node node, const Frame& f) {
  put_fixed(node, "X", f.x);
  put_fixed(node, "Y", f.y);
  put_fixed(node, "Z", f.z);
  put_fixed(node, "A", f.a);
  put_fixed(node, "B", f.b);
  put_fixed(node, "C", f.c);
}

std::string to_text(const pugi::xml_document& doc) {
  std::ostringstream out;
  doc.document_element().print(out, "", pugi::format_raw);
  return out.str();
}

pugi::xml_document message_root(const char* root, const char* name, pugi::xml_node& element) {
  pugi::xml_document doc;
  element = doc.append_child(root).append_child(name);
  return doc;
}

pugi::xml_document command_root(const char* name, std::uint32_t sequence, pugi::xml_node& element) {
  pugi::xml_document doc = message_root("Thermocell", name, element);
  element.append_attribute("Seq") = sequence;
  return doc;
}

// A required numeric attribute: present once, a finite number.
bool number(pugi::xml_node node, const char* name, double& out, std::string& error) {
  const pugi::xml_attribute a = node.attribute(name);
  if (!a) {
    error = std::string("<") + node.name() + "> lacks attribute " + name;
    return false;
  }
  const std::string_view text = a.value();
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  if (ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(out)) {
    error = std::string("<") + node.name() + "> " + name + "=\"" + std::string(text) + "\" is not a finite number";
    return false;
  }
  return true;
}

bool integer(pugi::xml_node node, const char* name, long long& out, std::string& error) {
  double v = 0;
  if (!number(node, name, v, error)) return false;
  // 2^53: beyond it a double no longer holds every whole number, and a cast of a
  // larger one is undefined.
  constexpr double kLargest = 9007199254740992.0;
  if (v != std::floor(v) || std::abs(v) > kLargest) {
    error = std::string("<") + node.name() + "> " + name + " is not a whole number within +-2^53";
    return false;
  }
  out = static_cast<long long>(v);
  return true;
}

bool frame(pugi::xml_node node, Frame& f, std::string& error) {
  return number(node, "X", f.x, error) && number(node, "Y", f.y, error) && number(node, "Z", f.z, error) &&
         number(node, "A", f.a, error) && number(node, "B", f.b, error) && number(node, "C", f.c, error);
}

bool sequence(pugi::xml_node node, std::uint32_t& out, std::string& error) {
  long long v = 0;
  if (!integer(node, "Seq", v, error)) return false;
  if (v < 0 || v > 0xFFFFFFFFll) {
    error = "Seq out of range";
    return false;
  }
  out = static_cast<std::uint32_t>(v);
  return true;
}

}  // namespace

std::string encode(const MoveCommand& m) {
  pugi::xml_node move;
  pugi::xml_document doc = command_root("Move", m.sequence, move);
  move.append_attribute("Type") = m.motion == MoveCommand::Motion::Ptp ? "PTP" : "LIN";
  move.append_attribute("Base") = m.base;
  move.append_attribute("Tool") = m.tool;
  put_fixed(move, "Vel", m.speed_pct);
  put_frame(move.append_child("Target"), m.target);
  return to_text(doc);
}

std::string encode(const StopCommand& s) {
  pugi::xml_node stop;
  pugi::xml_document doc = command_root("Stop", s.sequence, stop);
  return to_text(doc);
}

std::string encode(const StateQuery& q) {
  pugi::xml_node state;
  pugi::xml_document doc = command_root("State", q.sequence, state);
  return to_text(doc);
}

namespace {

// Parses one message: `root` holding exactly one element without duplicated
// attributes (pugixml would quietly take the first). Returns that element, or an
// empty node with `error` set.
pugi::xml_node message_body(pugi::xml_document& doc, std::string_view xml, const char* root, std::string& error) {
  const pugi::xml_parse_result parsed = doc.load_buffer(xml.data(), xml.size(), pugi::parse_default, pugi::encoding_utf8);
  if (!parsed) {
    error = std::string("malformed XML at byte ") + std::to_string(parsed.offset) + ": " + parsed.description();
    return {};
  }
  const pugi::xml_node top = doc.document_element();
  if (std::string_view(top.name()) != root) {
    error = std::string("expected a <") + root + "> message, got <" + top.name() + ">";
    return {};
  }
  const pugi::xml_node body = top.first_child();
  if (!body || body.next_sibling()) {
    error = std::string("a <") + root + "> message holds exactly one element";
    return {};
  }
  for (pugi::xml_node n : {body, body.first_child(), body.first_child().next_sibling()}) {
    if (!n) continue;
    for (pugi::xml_attribute a = n.first_attribute(); a; a = a.next_attribute()) {
      for (pugi::xml_attribute b = a.next_attribute(); b; b = b.next_attribute()) {
        if (std::string_view(a.name()) == b.name()) {
          error = std::string("<") + n.name() + "> has attribute " + a.name() + " twice";
          return {};
        }
      }
    }
  }
  return body;
}

}  // namespace

std::string encode(const Accepted& a) {
  pugi::xml_node e;
  pugi::xml_document doc = message_root("Robot", "Accepted", e);
  e.append_attribute("Seq") = a.sequence;
  return to_text(doc);
}

std::string encode(const InPosition& p) {
  pugi::xml_node e;
  pugi::xml_document doc = message_root("Robot", "InPosition", e);
  e.append_attribute("Seq") = p.sequence;
  put_frame(e.append_child("Pos"), p.actual);
  pugi::xml_node axis = e.append_child("Axis");
  for (int k = 0; k < 6; ++k) put_fixed(axis, ("A" + std::to_string(k + 1)).c_str(), p.axes[static_cast<std::size_t>(k)]);
  return to_text(doc);
}

std::string encode(const RobotError& r) {
  pugi::xml_node e;
  pugi::xml_document doc = message_root("Robot", "Error", e);
  e.append_attribute("Seq") = r.sequence;
  e.append_attribute("Code") = r.code;
  e.text().set(r.text.c_str());
  return to_text(doc);
}

std::string encode(const RobotState& s) {
  pugi::xml_node e;
  pugi::xml_document doc = message_root("Robot", "State", e);
  static constexpr const char* kModes[] = {"T1", "T2", "AUT", "EXT"};
  e.append_attribute("Mode") = kModes[static_cast<int>(s.mode)];
  e.append_attribute("Drives") = s.drives_on ? 1 : 0;
  e.append_attribute("Program") = s.program_running ? "RUNNING" : "STOPPED";
  e.append_attribute("EStop") = s.emergency_stop ? 1 : 0;
  return to_text(doc);
}

Decoded decode_robot(std::string_view xml) {
  Decoded out;
  pugi::xml_document doc;
  std::string& error = out.error;
  const pugi::xml_node body = message_body(doc, xml, "Robot", error);
  if (!body) return out;
  const std::string_view name = body.name();
  if (name == "Accepted") {
    Accepted a;
    if (sequence(body, a.sequence, error)) out.message = a;
  } else if (name == "InPosition") {
    InPosition p;
    const pugi::xml_node axis = body.child("Axis");
    bool ok = sequence(body, p.sequence, error) && body.child("Pos") && frame(body.child("Pos"), p.actual, error) && axis;
    for (int k = 0; ok && k < 6; ++k) ok = number(axis, ("A" + std::to_string(k + 1)).c_str(), p.axes[k], error);
    if (ok) {
      out.message = p;
    } else if (error.empty()) {
      error = "<InPosition> needs <Pos> and <Axis>";
    }
  } else if (name == "Error") {
    RobotError e;
    long long code = 0;
    if (sequence(body, e.sequence, error) && integer(body, "Code", code, error)) {
      e.code = static_cast<int>(code);
      e.text = body.text().as_string();
      out.message = e;
    }
  } else if (name == "State") {
    RobotState s;
    const std::string_view mode = body.attribute("Mode").value();
    if (mode == "T1") s.mode = RobotState::Mode::T1;
    else if (mode == "T2") s.mode = RobotState::Mode::T2;
    else if (mode == "AUT") s.mode = RobotState::Mode::Aut;
    else if (mode == "EXT") s.mode = RobotState::Mode::Ext;
    else {
      error = "<State> Mode=\"" + std::string(mode) + "\" is not T1, T2, AUT or EXT";
      return out;
    }
    long long drives = 0, estop = 0;
    if (integer(body, "Drives", drives, error) && integer(body, "EStop", estop, error)) {
      s.drives_on = drives != 0;
      s.emergency_stop = estop != 0;
      s.program_running = std::string_view(body.attribute("Program").value()) == "RUNNING";
      out.message = s;
    }
  } else {
    error = "unknown robot message <" + std::string(name) + ">";
  }
  return out;
}

DecodedAs<Command> decode_command(std::string_view xml) {
  DecodedAs<Command> out;
  pugi::xml_document doc;
  std::string& error = out.error;
  const pugi::xml_node body = message_body(doc, xml, "Thermocell", error);
  if (!body) return out;
  const std::string_view name = body.name();
  if (name == "Move") {
    MoveCommand m;
    const std::string_view type = body.attribute("Type").value();
    long long base = 0, tool = 0;
    if (type == "PTP") m.motion = MoveCommand::Motion::Ptp;
    else if (type == "LIN") m.motion = MoveCommand::Motion::Lin;
    else {
      error = "<Move> Type=\"" + std::string(type) + "\" is not PTP or LIN";
      return out;
    }
    if (!sequence(body, m.sequence, error) || !integer(body, "Base", base, error) || !integer(body, "Tool", tool, error) ||
        !number(body, "Vel", m.speed_pct, error)) {
      return out;
    }
    if (!body.child("Target")) {
      error = "<Move> needs <Target>";
      return out;
    }
    if (!frame(body.child("Target"), m.target, error)) return out;
    if (m.speed_pct <= 0 || m.speed_pct > 100) {
      error = "<Move> Vel must be in (0, 100] %";
      return out;
    }
    m.base = static_cast<int>(base);
    m.tool = static_cast<int>(tool);
    out.message = m;
  } else if (name == "Stop") {
    StopCommand c;
    if (sequence(body, c.sequence, error)) out.message = c;
  } else if (name == "State") {
    StateQuery q;
    if (sequence(body, q.sequence, error)) out.message = q;
  } else {
    error = "unknown command <" + std::string(name) + ">";
  }
  return out;
}

Framer::Framer(std::string_view root) : open_("<" + std::string(root)), close_("</" + std::string(root) + ">") {}

Framer::Output Framer::feed(std::string_view bytes) {
  Output out;
  buffer_.append(bytes);
  const std::string_view open = open_, close = close_;
  while (true) {
    const auto start = buffer_.find(open);
    if (start == std::string::npos) {
      // Only whitespace may stand between messages.
      if (buffer_.find_first_not_of(" \t\r\n") != std::string::npos && buffer_.size() > open.size()) {
        out.error = "bytes that are no " + open_ + "> message: '" + buffer_.substr(0, 40) + "'";
        buffer_.clear();
      }
      break;
    }
    if (buffer_.find_first_not_of(" \t\r\n") < start) {
      out.error = "bytes before a " + open_ + "> message: '" + buffer_.substr(0, std::min<std::size_t>(start, 40)) + "'";
      buffer_.erase(0, start);
      continue;
    }
    const auto end = buffer_.find(close, start);
    if (end == std::string::npos) {
      if (buffer_.size() - start > kMaxMessageBytes) {
        out.error = "a message longer than " + std::to_string(kMaxMessageBytes) + " bytes";
        buffer_.clear();
      }
      break;
    }
    out.messages.push_back(buffer_.substr(start, end + close.size() - start));
    buffer_.erase(0, end + close.size());
  }
  return out;
}

}  // namespace thermocell::eki
