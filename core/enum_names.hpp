#pragma once

#include <optional>
#include <string_view>

namespace thermocell {

// The enum value whose to_string is `name`, walking the values from the first to
// `last`, so that a name read back (a journal, a status) is always one to_string
// gives; nothing for any other name. The enum's values must run 0, 1, ... last.
template <typename Enum>
std::optional<Enum> enum_from_string(std::string_view name, Enum last) {
  for (int i = 0; i <= static_cast<int>(last); ++i) {
    if (to_string(static_cast<Enum>(i)) == name) return static_cast<Enum>(i);
  }
  return std::nullopt;
}

}  // namespace thermocell
