// The CLI when memory runs out: a bounded address space (RLIMIT_AS, set by the shell's ulimit in
// the child only) that a small input fits in and a large one does not. The large input must end
// with the CLI's own "out of memory" line and exit 1: never std::bad_alloc's bare "what()", an
// abort, or the OOM killer.

#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// The child's address space, KiB: the CLI with its libraries (OSMesa, OpenCV, Ceres) maps about
// 400 MB before it reads anything.
constexpr long kAddressSpaceKib = 600 * 1024;

std::string LimitedCli(const std::string& args) {
  const char* cli = std::getenv("HANDFIT_CLI");
  return "ulimit -v " + std::to_string(kAddressSpaceKib) + " && exec " + (cli == nullptr ? "" : cli) + " " + args;
}

TEST(CliMemory, RunningOutOfMemoryIsOneClearLine) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space: RLIMIT_AS cannot bound it";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space: RLIMIT_AS cannot bound it";
#endif
#endif
  const auto dir = testing::CreateTestDir();
  const auto small = dir / "small.json", large = dir / "large.json", out = dir / "out.json";
  // Both refused for their units: what differs is only the memory the parse needs (the 100 MiB
  // string is held about four times over while it is read: the file, its copy, the token, the value).
  std::ofstream(small) << R"({"units": "furlong", "markers": {}})";
  {
    std::ofstream f(large);
    f << R"({"units": ")";
    const std::string megabyte(1 << 20, 'x');
    for (int i = 0; i < 100; ++i) f << megabyte;
    f << R"(", "markers": {}})";
  }
  const testing::CliResult fits =
      testing::RunCommand(LimitedCli("fit --markers " + small.string() + " --out " + out.string()));
  ASSERT_EQ(fits.exit_code, 1) << fits.output;
  ASSERT_THAT(fits.output, HasSubstr("unsupported units 'furlong'")) << "the limit leaves no room for a small input";
  const testing::CliResult r =
      testing::RunCommand(LimitedCli("fit --markers " + large.string() + " --out " + out.string()));
  EXPECT_EQ(r.exit_code, 1) << r.output.substr(0, 2000);
  EXPECT_THAT(r.output,
              HasSubstr("handfit: error: out of memory: the inputs need more memory than this machine can give"));
  EXPECT_THAT(r.output, Not(HasSubstr("std::bad_alloc")));
  EXPECT_THAT(r.output, Not(HasSubstr("terminate")));
  EXPECT_FALSE(std::filesystem::exists(out));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace handfit
