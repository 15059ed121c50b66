// The pose file reader (handfit.pose/1, hand/pose_io.h): an accepted pose is finite.

#include <cmath>

#include "hand/pose_io.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  static const HandModel model;
  const std::optional<Json> json = fuzz::AsJson(data, size);
  if (!json) return 0;
  const auto pose = fuzz::Accepted([&] { return PoseFromJson(model, *json, "fuzz"); });
  if (!pose) return 0;
  for (int dof = 0; dof < kNumDofs; ++dof) FUZZ_EXPECT(std::isfinite((*pose)[dof]));
  return 0;
}
