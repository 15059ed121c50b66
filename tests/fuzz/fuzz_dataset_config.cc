// The dataset config reader (handfit.dataset-config/1, dataset/dataset_config.h): an accepted
// config has resolutions within the memory budget.

#include "core/image_limits.h"
#include "dataset/dataset_config.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const std::optional<Json> json = fuzz::AsJson(data, size);
  if (!json) return 0;
  const auto config = fuzz::Accepted([&] { return dataset::DatasetConfigFromJson(*json, "fuzz", HANDFIT_SCENES_DIR); });
  if (!config) return 0;
  for (const auto& [w, h] : config->rig.resolutions) FUZZ_EXPECT(int64_t{w} * h <= kMaxImagePixels);
  return 0;
}
