#pragma once
// Checked conversions of command-line and config text to numbers: the whole text must be the
// number, in range, in the type it is ("-5" is no count and no seed; it never wraps to 2^64 - 5).

#include <cstdint>
#include <limits>
#include <string>

namespace handfit {

// A non-negative integer written in decimal digits only (no sign, no spaces), at most `max`.
// Throws std::invalid_argument "<what> '<text>' ..." naming the range otherwise.
uint64_t ParseUnsigned(const std::string& text, const std::string& what,
                       uint64_t max = std::numeric_limits<uint64_t>::max());

}  // namespace handfit
