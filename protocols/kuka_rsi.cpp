#include "protocols/kuka_rsi.hpp"

#include <charconv>
#include <cmath>
#include <cstring>

#include "core/enum_names.hpp"

namespace thermocell::rsi {

constexpr std::string_view kParseErrorNames[] = {"none",
                                                 "datagram larger than 4096 bytes",
                                                 "not the expected root element (<Rob> or <Sen>)",
                                                 "truncated or malformed XML",
                                                 "no IPOC",
                                                 "a value is not a number",
                                                 "a value is not finite",
                                                 "an element appears twice"};

std::string_view to_string(ParseError error) {
  return name_at(kParseErrorNames, error);
}

namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

// A cursor over the datagram; every read checks the end, nothing allocates.
struct Cursor {
  const char* p;
  const char* end;
  void skip_space() {
    while (p < end && is_space(*p)) ++p;
  }
  bool starts(std::string_view s) const { return static_cast<std::size_t>(end - p) >= s.size() && std::memcmp(p, s.data(), s.size()) == 0; }
};

ParseError parse_number(std::string_view text, double& out) {
  while (!text.empty() && is_space(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_space(text.back())) text.remove_suffix(1);
  if (text.empty()) return ParseError::BadNumber;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  if (ec != std::errc() || ptr != text.data() + text.size()) return ParseError::BadNumber;
  if (!std::isfinite(out)) return ParseError::NotFinite;
  return ParseError::None;
}

template <class Int>
ParseError parse_integer(std::string_view text, Int& out) {
  while (!text.empty() && is_space(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_space(text.back())) text.remove_suffix(1);
  if (text.empty()) return ParseError::BadNumber;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  if (ec != std::errc() || ptr != text.data() + text.size()) return ParseError::BadNumber;
  return ParseError::None;
}

struct Attribute {
  std::string_view name;
  std::string_view value;
};

// Reads `name="value"` pairs up to the end of the tag; `self_closing` tells "/>".
ParseError read_attributes(Cursor& c, Attribute* attributes, std::size_t capacity, std::size_t& count, bool& self_closing) {
  count = 0;
  while (true) {
    c.skip_space();
    if (c.p >= c.end) return ParseError::Truncated;
    if (*c.p == '>') {
      ++c.p;
      self_closing = false;
      return ParseError::None;
    }
    if (c.starts("/>")) {
      c.p += 2;
      self_closing = true;
      return ParseError::None;
    }
    const char* name = c.p;
    while (c.p < c.end && !is_space(*c.p) && *c.p != '=' && *c.p != '>' && *c.p != '/') ++c.p;
    const std::string_view attribute_name(name, static_cast<std::size_t>(c.p - name));
    c.skip_space();
    if (c.p >= c.end || *c.p != '=' || attribute_name.empty()) return ParseError::Truncated;
    ++c.p;
    c.skip_space();
    if (c.p >= c.end || (*c.p != '"' && *c.p != '\'')) return ParseError::Truncated;
    const char quote = *c.p++;
    const char* value = c.p;
    while (c.p < c.end && *c.p != quote) ++c.p;
    if (c.p >= c.end) return ParseError::Truncated;
    const std::string_view attribute_value(value, static_cast<std::size_t>(c.p - value));
    ++c.p;
    if (count < capacity) attributes[count++] = {attribute_name, attribute_value};
  }
}

// Six named numbers among the element's attributes (X..C or A1..A6); missing ones stay.
ParseError read_six(const Attribute* attributes, std::size_t count, const std::string_view (&names)[6], double* const (&slots)[6]) {
  for (std::size_t i = 0; i < count; ++i) {
    for (int k = 0; k < 6; ++k) {
      if (attributes[i].name == names[k]) {
        if (const ParseError e = parse_number(attributes[i].value, *slots[k]); e != ParseError::None) return e;
      }
    }
  }
  return ParseError::None;
}

constexpr std::string_view kCartesianNames[6] = {"X", "Y", "Z", "A", "B", "C"};
constexpr std::string_view kAxisNames[6] = {"A1", "A2", "A3", "A4", "A5", "A6"};

ParseError read_cartesian(const Attribute* attributes, std::size_t count, Cartesian& out) {
  return read_six(attributes, count, kCartesianNames, {&out.x, &out.y, &out.z, &out.a, &out.b, &out.c});
}

ParseError read_axes(const Attribute* attributes, std::size_t count, Axes& out) {
  return read_six(attributes, count, kAxisNames, {&out[0], &out[1], &out[2], &out[3], &out[4], &out[5]});
}

// Walks `<Root attributes>` and its child elements up to `</Root>`: `on_root` sees the
// root's attributes, `on_element` each child's name, attributes and text. Both
// packets are flat, so nested elements are not expected.
template <class OnRoot, class OnElement>
ParseError walk(std::string_view datagram, std::string_view root, OnRoot on_root, OnElement on_element) {
  if (datagram.size() > kMaxPacketBytes) return ParseError::TooLarge;
  Cursor c{datagram.data(), datagram.data() + datagram.size()};
  c.skip_space();
  if (c.starts("<?xml")) {
    while (c.p < c.end && !c.starts("?>")) ++c.p;
    if (c.p >= c.end) return ParseError::Truncated;
    c.p += 2;
    c.skip_space();
  }
  if (!c.starts("<") || (c.p + 1 + root.size() > c.end) || std::memcmp(c.p + 1, root.data(), root.size()) != 0) {
    return ParseError::NotRob;
  }
  c.p += 1 + root.size();
  Attribute attributes[16];
  std::size_t count = 0;
  bool self_closing = false;
  if (const ParseError e = read_attributes(c, attributes, 16, count, self_closing); e != ParseError::None) return e;
  if (self_closing) return ParseError::MissingIpoc;
  on_root(attributes, count);
  while (true) {
    c.skip_space();
    if (c.p >= c.end) return ParseError::Truncated;
    if (c.starts("</")) {
      c.p += 2;
      if (!c.starts(root)) return ParseError::Truncated;
      break;
    }
    if (*c.p != '<') {  // text between elements
      ++c.p;
      continue;
    }
    ++c.p;
    const char* name = c.p;
    while (c.p < c.end && !is_space(*c.p) && *c.p != '>' && *c.p != '/') ++c.p;
    const std::string_view element(name, static_cast<std::size_t>(c.p - name));
    if (const ParseError e = read_attributes(c, attributes, 16, count, self_closing); e != ParseError::None) return e;
    std::string_view text;
    if (!self_closing) {
      const char* start = c.p;
      while (c.p < c.end && *c.p != '<') ++c.p;
      text = std::string_view(start, static_cast<std::size_t>(c.p - start));
      // The closing tag of this element.
      if (!c.starts("</")) return ParseError::Truncated;
      c.p += 2;
      if (!c.starts(element)) return ParseError::Truncated;
      c.p += element.size();
      c.skip_space();
      if (c.p >= c.end || *c.p != '>') return ParseError::Truncated;
      ++c.p;
    }
    if (const ParseError e = on_element(element, attributes, count, text); e != ParseError::None) return e;
  }
  return ParseError::None;
}

void read_type(const Attribute* attributes, std::size_t count, std::array<char, 32>& type) {
  for (std::size_t i = 0; i < count; ++i) {
    if (attributes[i].name == "Type" || attributes[i].name == "TYPE") {
      const std::size_t n = std::min(attributes[i].value.size(), type.size() - 1);
      std::memcpy(type.data(), attributes[i].value.data(), n);
    }
  }
}

bool once(bool& seen) {
  const bool first = !seen;
  seen = true;
  return first;
}

}  // namespace

ParseError parse_robot(std::string_view datagram, RobotPacket& packet) {
  packet = RobotPacket{};
  bool has_ipoc = false;
  const ParseError e = walk(
      datagram, "Rob", [&](const Attribute* a, std::size_t n) { read_type(a, n, packet.type); },
      [&](std::string_view element, const Attribute* attributes, std::size_t count, std::string_view text) {
        if (element == "RIst") {
          if (!once(packet.has_actual)) return ParseError::Duplicate;
          return read_cartesian(attributes, count, packet.actual);
        }
        if (element == "RSol") {
          if (!once(packet.has_commanded)) return ParseError::Duplicate;
          return read_cartesian(attributes, count, packet.commanded);
        }
        if (element == "AIPos") {
          if (!once(packet.has_axes_actual)) return ParseError::Duplicate;
          return read_axes(attributes, count, packet.axes_actual);
        }
        if (element == "ASPos") {
          if (!once(packet.has_axes_commanded)) return ParseError::Duplicate;
          return read_axes(attributes, count, packet.axes_commanded);
        }
        if (element == "Delay") {
          if (!once(packet.has_delay)) return ParseError::Duplicate;
          for (std::size_t i = 0; i < count; ++i) {
            if (attributes[i].name == "D") return parse_integer(attributes[i].value, packet.delay);
          }
          return ParseError::None;
        }
        if (element == "Digin") {
          if (!once(packet.has_digital_in)) return ParseError::Duplicate;
          return parse_integer(text, packet.digital_in);
        }
        if (element == "IPOC") {
          if (!once(has_ipoc)) return ParseError::Duplicate;
          return parse_integer(text, packet.ipoc);
        }
        return ParseError::None;
      });
  if (e != ParseError::None) return e;
  return has_ipoc ? ParseError::None : ParseError::MissingIpoc;
}

ParseError parse_sensor(std::string_view datagram, SensorPacket& packet) {
  packet = SensorPacket{};
  bool has_ipoc = false, has_stop = false, has_digital_out = false;
  const ParseError e = walk(
      datagram, "Sen", [&](const Attribute* a, std::size_t n) { read_type(a, n, packet.type); },
      [&](std::string_view element, const Attribute* attributes, std::size_t count, std::string_view text) {
        if (element == "RKorr") {
          if (!once(packet.has_cartesian)) return ParseError::Duplicate;
          return read_cartesian(attributes, count, packet.cartesian);
        }
        if (element == "AKorr") {
          if (!once(packet.has_axes)) return ParseError::Duplicate;
          return read_axes(attributes, count, packet.axes);
        }
        if (element == "Stop") {
          if (!once(has_stop)) return ParseError::Duplicate;
          int stop = 0;
          const ParseError s = parse_integer(text, stop);
          packet.stop = stop != 0;
          return s;
        }
        if (element == "Digout") {
          if (!once(has_digital_out)) return ParseError::Duplicate;
          return parse_integer(text, packet.digital_out);
        }
        if (element == "IPOC") {
          if (!once(has_ipoc)) return ParseError::Duplicate;
          return parse_integer(text, packet.ipoc);
        }
        return ParseError::None;
      });
  if (e != ParseError::None) return e;
  return has_ipoc ? ParseError::None : ParseError::MissingIpoc;
}

namespace {

// Appends to a fixed buffer; `ok` turns false once it would overflow.
struct Writer {
  char* p;
  char* end;
  bool ok = true;
  void text(std::string_view s) {
    if (static_cast<std::size_t>(end - p) < s.size()) {
      ok = false;
      return;
    }
    std::memcpy(p, s.data(), s.size());
    p += s.size();
  }
  void number(double v) {
    const auto [ptr, ec] = std::to_chars(p, end, v, std::chars_format::fixed, 4);
    if (ec != std::errc()) {
      ok = false;
      return;
    }
    p = ptr;
  }
  void integer(std::uint64_t v) {
    const auto [ptr, ec] = std::to_chars(p, end, v);
    if (ec != std::errc()) {
      ok = false;
      return;
    }
    p = ptr;
  }
};

// <Name X="" ... C=""/> or <Name A1="" ... A6=""/>, `open` being "<Name".
void put_six(Writer& w, std::string_view open, const std::string_view (&names)[6], const double (&values)[6]) {
  w.text(open);
  for (int i = 0; i < 6; ++i) {
    w.text(i == 0 ? " " : "\" ");
    w.text(names[i]);
    w.text("=\"");
    w.number(values[i]);
  }
  w.text("\"/>");
}

void put_cartesian(Writer& w, std::string_view open, const Cartesian& k) {
  put_six(w, open, kCartesianNames, {k.x, k.y, k.z, k.a, k.b, k.c});
}

void put_axes(Writer& w, std::string_view open, const Axes& a) {
  put_six(w, open, kAxisNames, {a[0], a[1], a[2], a[3], a[4], a[5]});
}

}  // namespace

std::size_t write_sensor(const SensorReply& reply, char* buffer, std::size_t capacity) {
  Writer w{buffer, buffer + capacity};
  w.text("<Sen Type=\"");
  w.text(reply.type);
  w.text("\">");
  if (reply.correction == SensorReply::Correction::CartesianRKorr) put_cartesian(w, "<RKorr", reply.cartesian);
  if (reply.correction == SensorReply::Correction::AxesAKorr) put_axes(w, "<AKorr", reply.axes);
  w.text("<Stop>");
  w.text(reply.stop ? "1" : "0");
  w.text("</Stop><Digout>");
  w.integer(reply.digital_out);
  w.text("</Digout><IPOC>");
  w.integer(reply.ipoc);
  w.text("</IPOC></Sen>");
  return w.ok ? static_cast<std::size_t>(w.p - buffer) : 0;
}

std::size_t write_robot(const RobotPacket& packet, char* buffer, std::size_t capacity) {
  Writer w{buffer, buffer + capacity};
  w.text("<Rob Type=\"");
  w.text(std::string_view(packet.type.data()));
  w.text("\">");
  if (packet.has_actual) put_cartesian(w, "<RIst", packet.actual);
  if (packet.has_commanded) put_cartesian(w, "<RSol", packet.commanded);
  if (packet.has_axes_actual) put_axes(w, "<AIPos", packet.axes_actual);
  if (packet.has_axes_commanded) put_axes(w, "<ASPos", packet.axes_commanded);
  if (packet.has_delay) {
    w.text("<Delay D=\"");
    w.integer(static_cast<std::uint64_t>(packet.delay < 0 ? 0 : packet.delay));
    w.text("\"/>");
  }
  if (packet.has_digital_in) {
    w.text("<Digin>");
    w.integer(packet.digital_in);
    w.text("</Digin>");
  }
  w.text("<IPOC>");
  w.integer(packet.ipoc);
  w.text("</IPOC></Rob>");
  return w.ok ? static_cast<std::size_t>(w.p - buffer) : 0;
}

}  // namespace thermocell::rsi
