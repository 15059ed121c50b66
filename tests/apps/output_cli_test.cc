// What the CLI's outputs promise (core/output_file.h), end to end: a device or stdout is written
// as a stream and never replaced, a directory is refused without a temporary left behind, batch
// results are streamed as they are fitted (bounded memory, kept when the run is killed), and two
// runs never write one batch output at once.

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <signal.h>
#include <sstream>
#include <string>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/json_io.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

namespace fs = std::filesystem;
using testing::CreateTestDir;
using ::testing::HasSubstr;
using testing::RunCli;

std::string Cli() {
  const char* cli = std::getenv("HANDFIT_CLI");
  return cli == nullptr ? std::string() : std::string(cli);
}

std::vector<std::string> Lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// A JSON Lines file of `n` marker sets (the nine gestures in turn).
fs::path WriteBatch(const fs::path& dir, int n) {
  std::vector<std::string> sets;
  for (const char* gesture : {"open", "fist", "point", "victory", "three", "four", "ok", "thumbs_up", "y"}) {
    const fs::path m = dir / (std::string(gesture) + ".json");
    EXPECT_EQ(RunCli("pose --gesture " + std::string(gesture) + " --markers-out " + m.string()).exit_code, 0);
    Json j = ReadJsonFile(m.string());
    sets.push_back(Json{{"units", "mm"}, {"markers", j["markers"]}}.dump());
  }
  fs::path batch = dir / ("batch_" + std::to_string(n) + ".jsonl");
  std::ofstream out(batch);
  for (int i = 0; i < n; ++i) out << sets[static_cast<size_t>(i) % sets.size()] << "\n";
  return batch;
}

struct ChildRun {
  int exit_code = -1;
  long max_rss_kb = 0;
};

// Runs the CLI with `args` (stdout and stderr to /dev/null) and returns its exit code and its own
// peak resident memory (wait4's rusage: this child only).
ChildRun RunCliMeasured(const std::vector<std::string>& args) {
  const std::string cli = Cli();
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv = {const_cast<char*>(cli.c_str())};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    execv(cli.c_str(), argv.data());
    _exit(127);
  }
  ChildRun run;
  int status = 0;
  struct rusage usage {};
  wait4(pid, &status, 0, &usage);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.max_rss_kb = usage.ru_maxrss;
  return run;
}

// Starts `handfit fit --markers batch --out out` in the background (output to /dev/null).
pid_t StartBatchFit(const fs::path& batch, const fs::path& out) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    const std::string cli = Cli();
    execl(cli.c_str(), cli.c_str(), "fit", "--markers", batch.c_str(), "--out", out.c_str(), nullptr);
    _exit(127);
  }
  return pid;
}

// Waits (up to 120 s) until `out` holds at least `min_bytes`.
void WaitForOutput(const fs::path& out, uintmax_t min_bytes) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  const auto bytes = [&] {
    std::error_code error;
    const uintmax_t n = fs::file_size(out, error);
    return error ? 0 : n;  // not created yet
  };
  while (std::chrono::steady_clock::now() < deadline && bytes() < min_bytes) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

TEST(CliOutput, DevFullIsReportedAndNotReplaced) {
  const fs::path dir = CreateTestDir();
  const fs::path batch = WriteBatch(dir, 3);
  for (const std::string& input : {(dir / "open.json").string(), batch.string()}) {
    const auto r = RunCli("fit --markers " + input + " --out /dev/full");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("write to '/dev/full' failed: No space left on device"));
    struct stat st {};
    ASSERT_EQ(::stat("/dev/full", &st), 0);
    EXPECT_TRUE(S_ISCHR(st.st_mode)) << "/dev/full was replaced by a file";
  }
}

TEST(CliOutput, StdoutGetsTheResultAndTheMessagesGoToStderr) {
  const fs::path dir = CreateTestDir();
  for (const std::string out : {"-", "/dev/stdout"}) {
    const auto r = testing::RunCommand(Cli() + " fit --markers " + (dir / "x").string() + " --out " + out);
    EXPECT_NE(r.exit_code, 0);  // the markers do not exist yet: a clean error, and /dev/stdout stays
  }
  WriteBatch(dir, 1);
  for (const std::string out : {"-", "/dev/stdout"}) {
    const fs::path captured = dir / "stdout.json";
    const auto r = testing::RunCommand(Cli() + " fit --markers " + (dir / "fist.json").string() + " --out " + out +
                                       " 2>" + (dir / "stderr.txt").string() + " >" + captured.string() + "; true");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const Json fit = ReadJsonFile(captured.string());  // stdout holds the result alone
    EXPECT_EQ(fit["status"], "ok") << out;
    std::ifstream err(dir / "stderr.txt");
    std::stringstream messages;
    messages << err.rdbuf();
    EXPECT_THAT(messages.str(), HasSubstr("wrote " + out));
  }
  struct stat st {};
  ASSERT_EQ(::lstat("/dev/stdout", &st), 0);
  EXPECT_TRUE(S_ISLNK(st.st_mode)) << "/dev/stdout is no longer a symlink";
}

TEST(CliOutput, ADirectoryIsRefusedWithoutATemporary) {
  const fs::path dir = CreateTestDir();
  const fs::path batch = WriteBatch(dir, 2);
  fs::create_directory(dir / "results");
  for (const std::string& input : {(dir / "open.json").string(), batch.string()}) {
    const auto r = RunCli("fit --markers " + input + " --out " + (dir / "results").string());
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("is a directory"));
  }
  EXPECT_TRUE(fs::is_empty(dir / "results"));
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_NE(e.path().extension(), ".tmp") << e.path();
}

// Memory must not grow with the batch: before streaming, every result line (about 4.6 KB) was
// held until the end, 1.9 GB for 200 000 lines.
TEST(CliOutput, BatchMemoryDoesNotGrowWithTheNumberOfLines) {
  const fs::path dir = CreateTestDir();
  const fs::path small = WriteBatch(dir, 500);
  const fs::path large = WriteBatch(dir, 20000);
  const ChildRun run_small = RunCliMeasured({"fit", "--markers", small.string(), "--out", (dir / "s.jsonl").string()});
  const ChildRun run_large = RunCliMeasured({"fit", "--markers", large.string(), "--out", (dir / "l.jsonl").string()});
  ASSERT_EQ(run_small.exit_code, 0);
  ASSERT_EQ(run_large.exit_code, 0);
  ASSERT_EQ(Lines(dir / "l.jsonl").size(), 20000u);
  // 19 500 more lines are about 90 MB of output; held in memory they would add at least that.
  constexpr long kMaxGrowthKb = 16 * 1024;
  EXPECT_LT(run_large.max_rss_kb - run_small.max_rss_kb, kMaxGrowthKb)
      << "peak RSS " << run_small.max_rss_kb << " kB for 500 lines, " << run_large.max_rss_kb << " kB for 20000";
}

TEST(CliOutput, AKilledBatchKeepsTheLinesItWrote) {
  const fs::path dir = CreateTestDir();
  const fs::path batch = WriteBatch(dir, 100000);
  const fs::path out = dir / "out.jsonl";
  const pid_t pid = StartBatchFit(batch, out);
  WaitForOutput(out, 50000);  // some lines written; the whole batch takes far longer
  ::kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  const std::vector<std::string> lines = Lines(out);
  ASSERT_GE(lines.size(), 5u) << "nothing of the fitted lines survived the kill";
  for (size_t i = 0; i + 1 < lines.size(); ++i) {  // the last line may be cut by the kill
    const Json j = Json::parse(lines[i]);
    EXPECT_EQ(j["line"], static_cast<int>(i) + 1);
    EXPECT_EQ(j["status"], "ok");
  }
}

TEST(CliOutput, TwoBatchesNeverWriteOneOutputAtOnce) {
  const fs::path dir = CreateTestDir();
  const fs::path batch = WriteBatch(dir, 100000);
  const fs::path out = dir / "out.jsonl";
  const pid_t pid = StartBatchFit(batch, out);
  WaitForOutput(out, 1);
  const auto second = RunCli("fit --markers " + (dir / "open.json").string() + " --batch --out " + out.string());
  ::kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_EQ(second.exit_code, 1) << second.output;
  EXPECT_THAT(second.output, HasSubstr("another process is writing it"));
  const std::vector<std::string> lines = Lines(out);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(Json::parse(lines[0])["line"], 1) << "the first run's output was overwritten";
}

}  // namespace
}  // namespace handfit
