#pragma once
// Error tier 1 (bad caller input, config or files): throw with the values in the message.
// Tier 2 (expected numerical outcomes) uses results/std::optional; tier 3 uses assert.

#include <charconv>
#include <sstream>
#include <stdexcept>
#include <string>

namespace handfit {

// Throws std::invalid_argument with `message` when `condition` is false. Never compiled out.
#define HANDFIT_CHECK(condition, message)                                   \
  do {                                                                      \
    if (!(condition)) {                                                     \
      std::ostringstream handfit_check_stream;                              \
      handfit_check_stream << message; /* NOLINT(bugprone-macro-parentheses) */ \
      throw std::invalid_argument(handfit_check_stream.str());              \
    }                                                                       \
  } while (false)

// Formats anything streamable; used to build messages outside HANDFIT_CHECK.
template <typename... Args>
std::string StrCat(const Args&... args) {
  std::ostringstream out;
  (out << ... << args);
  return out.str();
}

// The shortest decimal form that reads back as exactly `value` ("2.0000001", "1e+300", "inf"):
// for messages about a value beside a bound, which the stream's default 6 digits would round onto
// the bound ("hand scale 2 outside [0.5, 2]").
inline std::string ExactNumber(double value) {
  char buffer[32];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, r.ptr);
}

}  // namespace handfit
