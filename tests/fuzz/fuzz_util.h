#pragma once
// What the libFuzzer targets share. A target feeds its input to one parser a user feeds; the
// parser's refusals are std::exceptions and end the run of that input normally. A finding is
// anything else: a crash, a sanitizer report, a timeout or memory blow-up (libFuzzer's -timeout,
// -rss_limit_mb), an exception of another type, or an accepted value that breaks a stated bound
// (FUZZ_EXPECT).

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

namespace handfit::fuzz {

inline std::string AsText(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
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
