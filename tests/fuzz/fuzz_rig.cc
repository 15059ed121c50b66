// The rig file reader (handfit.rig/1, scenes/scene.h): an accepted rig passes its checks and gives
// a calibration that passes its own.

#include "scenes/scene.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const std::optional<Json> json = fuzz::AsJson(data, size);
  if (!json) return 0;
  const auto rig = fuzz::Accepted([&] { return RigFromJson(*json, "fuzz"); });
  if (!rig) return 0;
  rig->Check();
  RigCalibration(*rig).Check();
  FUZZ_EXPECT(Cam1FromWorld(*rig).matrix().allFinite());
  return 0;
}
