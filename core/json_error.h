#pragma once
// The reason in a JSON library error, for messages that name the file themselves: nlohmann's
// what() starts with its own tag ("[json.exception.out_of_range.406] number overflow parsing
// '1e999'"), which means nothing to a user.

#include <string>

#include <nlohmann/json.hpp>

namespace handfit {

// "number overflow parsing '1e999'", "syntax error while parsing value - ...".
inline std::string JsonErrorReason(const nlohmann::json::exception& e) {
  const std::string what = e.what();
  const size_t tag_end = what.rfind("] ", what.find(' '));
  return what.rfind("[json.exception.", 0) == 0 && tag_end != std::string::npos ? what.substr(tag_end + 2) : what;
}

}  // namespace handfit
