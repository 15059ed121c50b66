// GenerateDataset's two kinds of workers in one process: child processes (the default, while
// this process has no OSMesa context) and threads (asked for, or the fallback once it has one)
// write the same bytes in both layouts; a failing worker process is reported naming its job;
// no child is left behind (waitpid finds none). One test: the order of its steps matters, since
// the first threaded run gives this process its OSMesa context for good.

#include <cerrno>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <sys/wait.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "dataset/dataset_config.h"
#include "dataset/generator.h"
#include "renderer/renderer.h"
#include "tests/dataset/dataset_cli_util.h"
#include "tests/test_util.h"

namespace handfit::dataset {
namespace {

namespace fs = std::filesystem;
using handfit::dataset::cli_test::ExpectSameTree;
using handfit::dataset::cli_test::SmallConfig;
using handfit::testing::CreateTestDir;
using ::testing::HasSubstr;

GenerateSummary Generate(const DatasetConfig& config, const fs::path& out, bool webdataset, bool processes) {
  GenerateOptions options;
  options.out_dir = out.string();
  options.count = 10;
  options.jobs = 2;
  options.version = "test";
  options.worker_processes = processes;
  if (webdataset) {
    options.layout.format = OutputFormat::kWebDataset;
    options.layout.samples_per_tar = 4;
  }
  std::ostringstream log;
  return GenerateDataset(config, options, log);
}

// No child process of this one is left, not even a zombie.
bool NoChildren() { return waitpid(-1, nullptr, WNOHANG) == -1 && errno == ECHILD; }

TEST(WorkerProcesses, ProcessesAndThreadsWriteTheSameBytesAndLeaveNoChildren) {
  ASSERT_FALSE(OsMesaUsedInProcess()) << "this test needs a process without OSMesa: run it alone";
  const fs::path base = CreateTestDir();
  const DatasetConfig config = LoadDatasetConfig(SmallConfig());

  DatasetConfig broken = config;
  broken.render.msaa_samples = 8;  // llvmpipe offers at most 4: each worker's renderer throws
  try {
    Generate(broken, base / "broken", false, true);
    ADD_FAILURE() << "a run whose workers cannot render succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("dataset: job "));
    EXPECT_THAT(e.what(), HasSubstr("of 2 (pid "));
    EXPECT_THAT(e.what(), HasSubstr("msaa_samples 8"));
  }
  EXPECT_FALSE(fs::exists(base / "broken"));
  EXPECT_TRUE(NoChildren());

  for (const bool webdataset : {false, true}) {
    SCOPED_TRACE(webdataset ? "webdataset" : "folders");
    const std::string layout = webdataset ? "wds" : "folders";
    const GenerateSummary processes = Generate(config, base / (layout + "_processes"), webdataset, true);
    EXPECT_TRUE(processes.worker_processes);
    EXPECT_EQ(processes.generated, 10u);
    EXPECT_FALSE(processes.gl_info.empty());
    EXPECT_GT(processes.timing.gl_s, 0.0);
    EXPECT_TRUE(NoChildren());
    EXPECT_FALSE(fs::exists(base / (layout + "_processes") / ".tmp"));
    EXPECT_FALSE(OsMesaUsedInProcess()) << "the parent of the worker processes made an OSMesa context";
  }
  for (const bool webdataset : {false, true}) {
    SCOPED_TRACE(webdataset ? "webdataset" : "folders");
    const std::string layout = webdataset ? "wds" : "folders";
    const GenerateSummary threads = Generate(config, base / (layout + "_threads"), webdataset, false);
    EXPECT_FALSE(threads.worker_processes);
    ExpectSameTree(base / (layout + "_processes"), base / (layout + "_threads"));
    // Processes asked for, but this process now has an OSMesa context: threads, the same bytes.
    const GenerateSummary fallback = Generate(config, base / (layout + "_fallback"), webdataset, true);
    EXPECT_FALSE(fallback.worker_processes);
    ExpectSameTree(base / (layout + "_processes"), base / (layout + "_fallback"));
  }
  EXPECT_TRUE(OsMesaUsedInProcess());
}

}  // namespace
}  // namespace handfit::dataset
