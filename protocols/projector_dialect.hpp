#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

// The laser projector's remote command language as a configurable dialect: LAP's
// remote API is not public, so every command is a template and every reply a
// pattern, loaded from a dialect file (config/projectors/). Pure: formatting
// commands and classifying reply lines, no I/O.
namespace thermocell::projector {

struct Dialect {
  std::string name;
  std::string line_end = "\r\n";
  // Command templates. Placeholders: {x} {y} {z} (mm, part coordinates), {size}
  // (mm), {n} (points in a polyline); numbers are written with three decimals.
  std::string hello, alignment, circle, cross, polyline_begin, polyline_point, polyline_end, blank, status;
  // Reply patterns (ECMAScript regular expressions, whole line). `error`: group 1
  // the code, group 2 the text. `alignment_reply`: group 1 the residual in mm.
  std::string ok = "^OK.*$";
  std::string error = "^ERR ([0-9]+) ?(.*)$";
  std::string alignment_reply = "^OK ALIGN ([0-9.]+)$";
};

// Fills a template; throws std::invalid_argument naming an unknown placeholder.
std::string format_command(std::string_view pattern, const std::map<std::string, double>& values);

struct Reply {
  enum class Kind { Ok, Error, Alignment, Unknown } kind = Kind::Unknown;
  int code = 0;
  std::string text;
  double residual_mm = 0;
};

// Compiles the dialect's patterns once; throws std::invalid_argument naming the
// pattern that does not compile.
class ReplyParser {
 public:
  explicit ReplyParser(const Dialect& dialect);
  ~ReplyParser();
  ReplyParser(ReplyParser&&) noexcept;
  ReplyParser& operator=(ReplyParser&&) noexcept;
  Reply parse(std::string_view line) const;

 private:
  struct Patterns;
  std::unique_ptr<Patterns> patterns_;
};

}  // namespace thermocell::projector
