// The rig file reader (handfit.rig/1, scenes/scene.h): an accepted rig passes its checks and gives
// a calibration that passes its own.

#include "scenes/scene.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  try {
    const RigSpec rig = RigFromJson(Json::parse(fuzz::AsText(data, size)), "fuzz");
    rig.Check();
    RigCalibration(rig).Check();
    FUZZ_EXPECT(Cam1FromWorld(rig).matrix().allFinite());
  } catch (const std::exception&) {
  }
  return 0;
}
