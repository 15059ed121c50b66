// The scene file reader (handfit.scene/1 with a named or inline rig, scenes/scene.h): an accepted
// scene has a rig that passes its own checks and images within the memory budget.

#include "core/image_limits.h"
#include "scenes/scene.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const std::optional<Json> json = fuzz::AsJson(data, size);
  if (!json) return 0;
  const auto scene = fuzz::Accepted([&] { return SceneFromJson(*json, "fuzz", HANDFIT_SCENES_DIR); });
  if (!scene) return 0;
  scene->rig.Check();
  const CameraIntrinsics& c = scene->rig.camera1;
  FUZZ_EXPECT(int64_t{c.width_px} * c.height_px <= kMaxImagePixels);
  RigCalibration(scene->rig).Check();
  return 0;
}
