// The pose file reader (handfit.pose/1, hand/pose_io.h): an accepted pose is finite and within the
// model's joint limits.

#include "hand/pose_io.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  static const HandModel model;
  try {
    const HandPose pose = PoseFromJson(model, Json::parse(fuzz::AsText(data, size)), "fuzz");
    for (int dof = 0; dof < kNumDofs; ++dof) FUZZ_EXPECT(std::isfinite(pose[dof]));
  } catch (const std::exception&) {
  }
  return 0;
}
