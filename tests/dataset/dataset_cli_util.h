#pragma once
// Helpers of the dataset CLI tests: the small test config, a dataset's files as bytes, and a
// child `handfit dataset` run to kill.

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "dataset/sample_io.h"

namespace handfit::dataset::cli_test {

// 160x120, MSAA 4, every background kind, removed markers and occluders.
// (A path join, not std::string + literal: GCC 12 at -O3 warns falsely on that, -Warray-bounds.)
inline std::string SmallConfig() {
  return (std::filesystem::path(HANDFIT_SOURCE_DIR) / "tests/dataset/data/small.json").string();
}

// Every file under `dir` except run records, temporaries and shard indexes: what a user gets.
inline std::map<std::string, std::string> ReadTree(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  std::map<std::string, std::string> files;
  for (auto it = fs::recursive_directory_iterator(dir); it != fs::recursive_directory_iterator(); ++it) {
    const std::string name = it->path().filename().string();
    if (name[0] == '.' || name == "shards") {
      if (it->is_directory()) it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file()) files[fs::relative(it->path(), dir).string()] = ReadFileBytes(it->path().string());
  }
  return files;
}

inline void ExpectSameTree(const std::filesystem::path& expected_dir, const std::filesystem::path& actual_dir) {
  const auto expected = ReadTree(expected_dir);
  const auto actual = ReadTree(actual_dir);
  ASSERT_EQ(expected.size(), actual.size()) << expected_dir << " vs " << actual_dir;
  for (const auto& [name, bytes] : expected) {
    auto it = actual.find(name);
    ASSERT_NE(it, actual.end()) << name << " missing in " << actual_dir;
    EXPECT_TRUE(it->second == bytes) << name << " differs";
  }
}

// Starts `handfit ARGS...` (HANDFIT_CLI) with its output written to `log_path` (discarded when
// empty) and SIGINT/SIGTERM at their default actions; returns its pid.
inline pid_t SpawnCli(const std::vector<std::string>& args, const std::string& log_path = "") {
  const char* cli = std::getenv("HANDFIT_CLI");
  if (cli == nullptr) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv = {const_cast<char*>(cli)};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    const int out_fd =
        log_path.empty() ? ::open("/dev/null", O_WRONLY) : ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(out_fd, 1);
    dup2(out_fd, 2);
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    execv(cli, argv.data());
    _exit(127);
  }
  return pid;
}

// SIGKILLs `pid` and reaps it; true when it was still running (killed, not exited).
inline bool KillAndReap(pid_t pid) {
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFSIGNALED(status);
}

}  // namespace handfit::dataset::cli_test
