#pragma once
// The reason in a JSON library error, for messages that name the file themselves: nlohmann's
// what() starts with its own tag ("[json.exception.out_of_range.406] number overflow parsing
// '1e999'"), which means nothing to a user, and quotes the token it stopped at in full, which
// for an unterminated string is the rest of the file.

#include <string>

#include <nlohmann/json.hpp>

#include "core/check.h"

namespace handfit {

// "number overflow parsing '1e999'", "syntax error while parsing value - ...; last read:
// '"xxxx...' (41943040 bytes)": the tag dropped, the quoted token shortened as Quoted does.
inline std::string JsonErrorReason(const nlohmann::json::exception& e) {
  std::string reason = e.what();
  const size_t tag_end = reason.rfind("] ", reason.find(' '));
  if (reason.rfind("[json.exception.", 0) == 0 && tag_end != std::string::npos) reason.erase(0, tag_end + 2);
  const size_t open = reason.find('\''), close = reason.rfind('\'');
  if (open == std::string::npos || close <= open) return reason;
  return reason.substr(0, open) + Quoted(std::string_view(reason).substr(open + 1, close - open - 1)) +
         reason.substr(close + 1);
}

}  // namespace handfit
