// The dataset's own index files as `dataset verify` and `dataset merge` read them: the input is
// written as a dataset's manifest.json, as a tar file's index, and as a shard index; verify must
// report problems (never throw or read outside the folder), the others refuse with exceptions
// naming the file and key.

#include <sstream>

#include "dataset/dataset_index.h"
#include "dataset/verify.h"
#include "dataset/webdataset_io.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const std::string text = fuzz::AsText(data, size);
  const std::filesystem::path dir = fuzz::FreshScratchDir();
  fuzz::WriteFile(dir / "manifest.json", text);
  const dataset::VerifyReport report = dataset::VerifyDataset(dir.string(), 1);
  FUZZ_EXPECT(!report.ok() || report.samples_checked > 0 || report.files_checked == 0);
  if (const std::optional<Json> json = fuzz::AsJson(data, size)) {
    fuzz::Accepted([&] { return dataset::ParseTarIndex(*json, "fuzz"); });
  }
  std::filesystem::create_directories(dir / "shards");
  fuzz::WriteFile(dir / "shards" / "shard-0-of-1.json", text);
  std::ostringstream log;
  fuzz::Accepted([&] {
    dataset::MergeShards((dir / "merged").string(), {dir.string()}, log);
    return true;
  });
  return 0;
}
