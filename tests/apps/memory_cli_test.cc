// The CLI when memory runs out: a bounded address space (RLIMIT_AS, set by the shell's ulimit in
// the child only) that a small input fits in and a large one does not. The large input must end
// with the CLI's own "out of memory" line and exit 1: never std::bad_alloc's bare "what()", an
// abort, or the OOM killer.

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/json_io.h"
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
  // Appended, not `"literal" + std::string`, on which GCC 12 warns falsely (GCC bug 105329).
  std::string command = "ulimit -v ";
  command += std::to_string(kAddressSpaceKib) + " && exec " + (cli == nullptr ? "" : cli) + " " + args;
  return command;
}

// `handfit fit --markers MARKERS --out OUT` under the address-space limit.
testing::CliResult FitUnderTheLimit(const std::filesystem::path& markers, const std::filesystem::path& out) {
  return testing::RunCommand(LimitedCli("fit --markers " + markers.string() + " --out " + out.string()));
}

#if defined(__SANITIZE_ADDRESS__)
#define HANDFIT_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HANDFIT_UNDER_ASAN 1
#endif
#endif

#ifdef HANDFIT_UNDER_ASAN
#define HANDFIT_SKIP_UNDER_ASAN() \
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space: RLIMIT_AS cannot bound it"
#else
#define HANDFIT_SKIP_UNDER_ASAN() (void)0
#endif

void ExpectOutOfMemoryLine(const testing::CliResult& r, const std::filesystem::path& out) {
  EXPECT_EQ(r.exit_code, 1) << r.output.substr(0, 2000);
  EXPECT_THAT(r.output,
              HasSubstr("handfit: error: out of memory: the inputs need more memory than this machine can give"));
  EXPECT_THAT(r.output, Not(HasSubstr("std::bad_alloc")));
  EXPECT_THAT(r.output, Not(HasSubstr("terminate")));
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(CliMemory, RunningOutOfMemoryIsOneClearLine) {
  HANDFIT_SKIP_UNDER_ASAN();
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
  const testing::CliResult fits = FitUnderTheLimit(small, out);
  ASSERT_EQ(fits.exit_code, 1) << fits.output;
  ASSERT_THAT(fits.output, HasSubstr("unsupported units 'furlong'")) << "the limit leaves no room for a small input";
  ExpectOutOfMemoryLine(FitUnderTheLimit(large, out), out);
  std::filesystem::remove_all(dir);
}

// Millions of small JSON arrays or numbers: running out of memory while the library builds them
// made its destructor allocate during the unwinding (std::terminate, exit 134); the parse now
// asks for the memory it will need before it builds anything.
TEST(CliMemory, AHugeJsonArrayIsOneClearLine) {
  HANDFIT_SKIP_UNDER_ASAN();
  const auto dir = testing::CreateTestDir();
  const auto out = dir / "out.json";
  const std::pair<const char*, int> shapes[] = {{"[0]", 6'000'000}, {"0", 20'000'000}};  // 24 MB and 40 MB
  for (const auto& [item, count] : shapes) {
    const auto file = dir / "array.json";
    {
      std::ofstream f(file);
      f << R"({"units": "mm", "markers": [)" << item;
      for (int i = 1; i < count; ++i) f << ',' << item;
      f << "]}";
    }
    SCOPED_TRACE(std::string(item) + " x " + std::to_string(count));
    ExpectOutOfMemoryLine(FitUnderTheLimit(file, out), out);
  }
  std::filesystem::remove_all(dir);
}

// The same array as one line of a batch: that line is an error line naming the cause, and the
// lines around it are fitted (the line's memory is given back when its parse gives up).
TEST(CliMemory, AHugeBatchLineIsAnErrorLineAndTheBatchGoesOn) {
  HANDFIT_SKIP_UNDER_ASAN();
  const auto dir = testing::CreateTestDir();
  const auto markers = dir / "open.json", batch = dir / "batch.jsonl", out = dir / "out.jsonl";
  ASSERT_EQ(testing::RunCli("pose --gesture open --markers-out " + markers.string()).exit_code, 0);
  const std::string good = Json{{"units", "mm"}, {"markers", ReadJsonFile(markers.string())["markers"]}}.dump();
  {
    std::ofstream f(batch);
    f << good << "\n"
      << R"({"units": "mm", "markers": [[0])";
    for (int i = 1; i < 6'000'000; ++i) f << ",[0]";
    f << "]}\n" << good << "\n";
  }
  const testing::CliResult r =
      testing::RunCommand(LimitedCli("fit --markers " + batch.string() + " --batch --out " + out.string()));
  EXPECT_EQ(r.exit_code, 0) << r.output.substr(0, 2000);
  EXPECT_THAT(r.output, HasSubstr("fitted 2 marker sets"));
  std::ifstream in(out);
  std::vector<Json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(Json::parse(line));
  ASSERT_EQ(lines.size(), 3U);
  EXPECT_EQ(lines[1]["line"], 2);
  EXPECT_EQ(lines[1]["status"], "error");
  EXPECT_THAT(lines[1]["message"].get<std::string>(), HasSubstr("out of memory"));
  EXPECT_NE(lines[0]["status"], "error");
  EXPECT_NE(lines[2]["status"], "error");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace handfit
