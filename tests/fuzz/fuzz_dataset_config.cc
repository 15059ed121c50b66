// The dataset config reader (handfit.dataset-config/1, dataset/dataset_config.h): an accepted
// config has resolutions within the memory budget.

#include "core/image_limits.h"
#include "dataset/dataset_config.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  try {
    const dataset::DatasetConfig config =
        dataset::DatasetConfigFromJson(Json::parse(fuzz::AsText(data, size)), "fuzz", HANDFIT_SCENES_DIR);
    for (const auto& [w, h] : config.rig.resolutions) FUZZ_EXPECT(int64_t{w} * h <= kMaxImagePixels);
  } catch (const std::exception&) {
  }
  return 0;
}
