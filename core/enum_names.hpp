#pragma once

#include <cstddef>
#include <optional>
#include <string_view>

namespace thermocell {

// An enum's names, for an enum whose values run 0, 1, ...: listed once, in the
// order of the values, and read by to_string (and so by enum_from_string).
template <typename Enum, std::size_t N>
constexpr std::string_view name_at(const std::string_view (&names)[N], Enum value,
                                   std::string_view unknown = "unknown") {
  const auto i = static_cast<std::size_t>(value);
  return i < N ? names[i] : unknown;
}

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
