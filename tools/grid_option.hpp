#pragma once

#include <optional>
#include <sstream>
#include <string>
#include <utility>

namespace thermocell::tools {

// A grid given on the command line as COLUMNSxROWS ("7x6"): columns and rows, or
// nothing when the text is anything else.
inline std::optional<std::pair<int, int>> parse_grid(const std::string& text) {
  int columns = 0, rows = 0;
  char x = 0;
  std::istringstream parse(text);
  if (!(parse >> columns >> x >> rows) || x != 'x' || parse.peek() != EOF) return std::nullopt;
  return std::pair{columns, rows};
}

}  // namespace thermocell::tools
