#pragma once
// What the libFuzzer targets share. A target feeds its input to one parser a user feeds; the
// parser's refusals (std::invalid_argument or std::runtime_error, which the CLI prints as one line
// naming the file and key) end the run of that input normally (Accepted). A finding is anything
// else: a crash, a sanitizer report, a timeout or memory blow-up (libFuzzer's -timeout,
// -rss_limit_mb), an exception of another type escaping the parser (a library's raw message such
// as nlohmann's type_error or an OpenCV assertion, std::bad_alloc, std::length_error), or an
// accepted value that breaks a stated bound (FUZZ_EXPECT, checked outside the refusal handler).

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <string>
#include <unistd.h>

#include "core/json_io.h"

namespace handfit::fuzz {

inline std::string AsText(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// The input as JSON, or nullopt when it is not JSON (the harness's own parse: not a finding).
inline std::optional<Json> AsJson(const uint8_t* data, size_t size) {
  Json json = Json::parse(AsText(data, size), nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return std::nullopt;
  return json;
}

// What `parse` returns, or nullopt when it refuses the input as the parsers do. Other exceptions
// are not caught: libFuzzer reports them as a finding.
template <typename Parse>
auto Accepted(Parse&& parse) -> std::optional<decltype(parse())> {
  try {
    return parse();
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
  return std::nullopt;
}

// A scratch folder of this process, emptied for each input (for the parsers that read files).
inline std::filesystem::path FreshScratchDir() {
  static const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("handfit_fuzz_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline void WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

}  // namespace handfit::fuzz

// An accepted input broke a bound the parser promises: report and abort, so libFuzzer saves it.
#define FUZZ_EXPECT(condition)                                                                            \
  do {                                                                                                    \
    if (!(condition)) {                                                                                   \
      std::fprintf(stderr, "fuzz: accepted input breaks '%s' (%s:%d)\n", #condition, __FILE__, __LINE__); \
      std::abort();                                                                                       \
    }                                                                                                     \
  } while (false)
