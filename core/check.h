#pragma once
// Error tier 1 (bad caller input, config or files): throw with the values in the message.
// Tier 2 (expected numerical outcomes) uses results/std::optional; tier 3 uses assert.

#include <charconv>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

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

// A value read from an input can be megabytes (a 40 MB string in a JSON file): a message shows
// at most its first kMaxShownBytes bytes, cut at a UTF-8 character boundary, and says how long
// the whole is, so that an error stays one readable line.
inline constexpr size_t kMaxShownBytes = 64;

// How many leading bytes of `text` a message shows: all, or kMaxShownBytes backed off to the
// start of a UTF-8 character.
inline size_t ShownBytes(std::string_view text) {
  if (text.size() <= kMaxShownBytes) return text.size();
  size_t cut = kMaxShownBytes;
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return cut;
}

// `text` itself when it has at most kMaxShownBytes bytes, else "<first bytes>... (N bytes)".
inline std::string Abbreviated(std::string_view text) {
  if (text.size() <= kMaxShownBytes) return std::string(text);
  return StrCat(text.substr(0, ShownBytes(text)), "... (", text.size(), " bytes)");
}

// `value` in single quotes for a message: "'furlong'", or "'xxxx...' (41943040 bytes)" when long.
inline std::string Quoted(std::string_view value) {
  if (value.size() <= kMaxShownBytes) return StrCat("'", value, "'");
  return StrCat("'", value.substr(0, ShownBytes(value)), "...' (", value.size(), " bytes)");
}

}  // namespace handfit
