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
#include <system_error>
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

// A scratch folder of this process, emptied for each input (for the parsers that read files) and
// removed when the process exits normally (libFuzzer ends a timed run, and a replay of inputs,
// with exit(); a crash leaves it behind beside the finding).
inline std::filesystem::path FreshScratchDir() {
  struct ScratchDir {
    std::filesystem::path path =
        std::filesystem::temp_directory_path() / ("handfit_fuzz_" + std::to_string(::getpid()));
    ScratchDir() = default;
    ScratchDir(const ScratchDir&) = delete;
    ScratchDir& operator=(const ScratchDir&) = delete;
    ~ScratchDir() {
      std::error_code ignored;  // nothing to report to at exit
      std::filesystem::remove_all(path, ignored);
    }
  };
  static const ScratchDir dir;
  std::filesystem::remove_all(dir.path);
  std::filesystem::create_directories(dir.path);
  return dir.path;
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
