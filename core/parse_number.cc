#include "core/parse_number.h"

#include <charconv>

#include "core/check.h"

namespace handfit {

uint64_t ParseUnsigned(const std::string& text, const std::string& what, uint64_t max) {
  const bool digits = !text.empty() && text.find_first_not_of("0123456789") == std::string::npos;
  HANDFIT_CHECK(digits, what << " " << Quoted(text) << " is not a non-negative integer (digits 0-9 only)");
  uint64_t value = 0;
  const std::from_chars_result r = std::from_chars(text.data(), text.data() + text.size(), value);
  HANDFIT_CHECK(r.ec == std::errc() && value <= max, what << " " << Quoted(text) << " is larger than " << max);
  return value;
}

}  // namespace handfit
