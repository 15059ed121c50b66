// The worker processes of `handfit dataset --jobs N` through the CLI: a worker killed with
// SIGKILL fails the run naming its job (and --resume then completes it), SIGTERM or SIGINT of
// the parent ends the workers too, and a worker's exception is reported with its message.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <signal.h>
#include <string>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/json_io.h"
#include "renderer/renderer.h"
#include "tests/dataset/dataset_cli_util.h"
#include "tests/test_util.h"

namespace handfit::dataset {
namespace {

namespace fs = std::filesystem;
using handfit::dataset::cli_test::ExpectSameTree;
using handfit::dataset::cli_test::KillAndReap;
using handfit::dataset::cli_test::SmallConfig;
using handfit::dataset::cli_test::SpawnCli;
using handfit::testing::CreateTestDir;
using handfit::testing::RunCli;
using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

constexpr int kCount = 24;

std::vector<std::string> GenerateArgv(const fs::path& out, const std::string& jobs) {
  return {"dataset", "--config",   SmallConfig(), "--count", std::to_string(kCount),
          "--out",   out.string(), "--jobs",      jobs};
}

// /proc/<pid>/stat: "pid (comm) state ppid ..."; nullopt when the process is gone.
std::optional<std::pair<char, pid_t>> StateAndParent(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat;
  if (!std::getline(in, stat)) return std::nullopt;
  const size_t close = stat.rfind(')');
  if (close == std::string::npos || close + 4 > stat.size()) return std::nullopt;
  const char state = stat[close + 2];
  return std::make_pair(state, static_cast<pid_t>(std::stol(stat.substr(close + 4))));
}

bool Running(pid_t pid) {
  const auto s = StateAndParent(pid);
  return s && s->first != 'Z' && s->first != 'X';
}

std::vector<pid_t> ChildrenOf(pid_t parent) {
  std::vector<pid_t> children;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(name));
    const auto s = StateAndParent(pid);
    if (s && s->second == parent && Running(pid)) children.push_back(pid);
  }
  return children;
}

// Waits (up to 60 s) until the run has its first complete sample and both worker processes.
std::vector<pid_t> WaitForWorkers(pid_t cli, const fs::path& dir) {
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (Clock::now() < deadline) {
    if (fs::is_directory(dir / "samples") && !fs::is_empty(dir / "samples")) {
      std::vector<pid_t> children = ChildrenOf(cli);
      if (children.size() == 2) return children;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return {};
}

// The wait status of `pid`, or nullopt (and SIGKILL) when it has not ended within 60 s.
std::optional<int> WaitWithDeadline(pid_t pid) {
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (Clock::now() < deadline) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return status;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  KillAndReap(pid);
  return std::nullopt;
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class DatasetWorkers : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!OsMesaAvailable()) GTEST_SKIP() << "no OSMesa context available";
    if (std::getenv("HANDFIT_CLI") == nullptr) GTEST_SKIP() << "HANDFIT_CLI not set";
  }
};

TEST_F(DatasetWorkers, AKilledWorkerFailsTheRunNamingItsJobAndResumeCompletesIt) {
  const fs::path base = CreateTestDir();
  const auto reference = RunCli("dataset --config " + SmallConfig() + " --count " + std::to_string(kCount) + " --out " +
                                (base / "reference").string() + " --jobs 1");
  ASSERT_EQ(reference.exit_code, 0) << reference.output;
  const fs::path dir = base / "killed";
  const pid_t cli = SpawnCli(GenerateArgv(dir, "2"), (base / "log").string());
  ASSERT_GT(cli, 0);
  const std::vector<pid_t> workers = WaitForWorkers(cli, dir);
  ASSERT_EQ(workers.size(), 2u) << "no two worker processes seen";
  ASSERT_EQ(kill(workers[0], SIGKILL), 0);
  const std::optional<int> status = WaitWithDeadline(cli);
  ASSERT_TRUE(status.has_value()) << "the run hung after its worker was killed";
  ASSERT_TRUE(WIFEXITED(*status)) << "wait status " << *status;
  EXPECT_EQ(WEXITSTATUS(*status), 1);
  const std::string log = ReadText(base / "log");
  EXPECT_THAT(log, HasSubstr("dataset: job "));
  EXPECT_THAT(log, HasSubstr(std::to_string(workers[0])));
  EXPECT_THAT(log, HasSubstr("by signal 9"));
  EXPECT_FALSE(Running(workers[1])) << "the other worker outlived the run";
  EXPECT_FALSE(fs::exists(dir / ".tmp")) << "a half-written sample was left behind";
  EXPECT_FALSE(fs::exists(dir / "manifest.json"));
  const auto resumed = RunCli("dataset --config " + SmallConfig() + " --count " + std::to_string(kCount) + " --out " +
                              dir.string() + " --jobs 2 --resume");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  ExpectSameTree(base / "reference", dir);
}

TEST_F(DatasetWorkers, SigtermOrSigintOfTheRunEndsItsWorkers) {
  for (const int sig : {SIGTERM, SIGINT}) {
    SCOPED_TRACE(strsignal(sig));
    const fs::path dir = CreateTestDir() / "signalled";
    const pid_t cli = SpawnCli(GenerateArgv(dir, "2"));
    ASSERT_GT(cli, 0);
    const std::vector<pid_t> workers = WaitForWorkers(cli, dir);
    ASSERT_EQ(workers.size(), 2u) << "no two worker processes seen";
    ASSERT_EQ(kill(cli, sig), 0);
    const std::optional<int> status = WaitWithDeadline(cli);
    ASSERT_TRUE(status.has_value());
    EXPECT_TRUE(WIFSIGNALED(*status) && WTERMSIG(*status) == sig) << "wait status " << *status;
    const auto deadline = Clock::now() + std::chrono::seconds(10);
    for (const pid_t worker : workers) {
      while (Running(worker) && Clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      EXPECT_FALSE(Running(worker)) << "worker " << worker << " outlived the run (an orphan)";
    }
  }
}

TEST_F(DatasetWorkers, AWorkerExceptionIsReportedWithItsMessageAndLeavesNothingBehind) {
  const fs::path base = CreateTestDir();
  Json config = ReadJsonFile(SmallConfig());
  config["render"]["msaa_samples"] = 8;  // llvmpipe offers at most 4: the worker's renderer throws
  config["name"] = "msaa8";
  WriteJsonFile((base / "msaa8.json").string(), config);
  const fs::path out = base / "out";
  const auto r =
      RunCli("dataset --config " + (base / "msaa8.json").string() + " --count 4 --jobs 2 --out " + out.string());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("dataset: job "));
  EXPECT_THAT(r.output, HasSubstr("msaa_samples 8"));
  EXPECT_FALSE(fs::exists(out)) << "a run that rendered nothing left its folder";
}

}  // namespace
}  // namespace handfit::dataset
