#include "protocols/projector_dialect.hpp"

#include <charconv>
#include <regex>
#include <stdexcept>

namespace thermocell::projector {

std::string format_command(std::string_view pattern, const std::map<std::string, double>& values) {
  std::string out;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '{') {
      out += pattern[i];
      continue;
    }
    const std::size_t close = pattern.find('}', i);
    if (close == std::string_view::npos) throw std::invalid_argument("unclosed '{' in '" + std::string(pattern) + "'");
    const std::string key(pattern.substr(i + 1, close - i - 1));
    const auto it = values.find(key);
    if (it == values.end()) throw std::invalid_argument("unknown placeholder {" + key + "} in '" + std::string(pattern) + "'");
    char text[64];
    const auto [end, ec] = key == "n" ? std::to_chars(text, text + sizeof(text), static_cast<long long>(it->second))
                                      : std::to_chars(text, text + sizeof(text), it->second, std::chars_format::fixed, 3);
    out.append(text, ec == std::errc() ? end : text);
    i = close;
  }
  return out;
}

struct ReplyParser::Patterns {
  std::regex ok, error, alignment;
};

namespace {

std::regex compile(const std::string& pattern, const char* which) {
  try {
    return std::regex(pattern, std::regex::ECMAScript);
  } catch (const std::regex_error& e) {
    throw std::invalid_argument(std::string("reply pattern '") + which + "' (" + pattern + ") does not compile: " + e.what());
  }
}

}  // namespace

ReplyParser::ReplyParser(const Dialect& dialect)
    : patterns_(std::make_unique<Patterns>(Patterns{compile(dialect.ok, "ok"), compile(dialect.error, "error"),
                                                    compile(dialect.alignment_reply, "alignment")})) {}
ReplyParser::~ReplyParser() = default;
ReplyParser::ReplyParser(ReplyParser&&) noexcept = default;
ReplyParser& ReplyParser::operator=(ReplyParser&&) noexcept = default;

Reply ReplyParser::parse(std::string_view line) const {
  const std::string text(line);
  std::smatch m;
  Reply r;
  // Alignment before ok: an alignment reply may also look like a plain "OK ...".
  if (std::regex_match(text, m, patterns_->alignment) && m.size() > 1) {
    const std::string value = m[1].str();
    double residual = 0;
    const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), residual);
    if (ec == std::errc() && end == value.data() + value.size()) {
      r.kind = Reply::Kind::Alignment;
      r.residual_mm = residual;
      return r;
    }
  }
  if (std::regex_match(text, m, patterns_->error)) {
    r.kind = Reply::Kind::Error;
    if (m.size() > 1) {
      const std::string code = m[1].str();
      std::from_chars(code.data(), code.data() + code.size(), r.code);
    }
    r.text = m.size() > 2 ? m[2].str() : text;
    return r;
  }
  if (std::regex_match(text, m, patterns_->ok)) {
    r.kind = Reply::Kind::Ok;
    r.text = text;
    return r;
  }
  r.text = text;
  return r;
}

}  // namespace thermocell::projector
