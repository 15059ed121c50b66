// The calibration reader (OpenCV FileStorage YAML or JSON with cv::stereoCalibrate names,
// vision/calibration_io.h): an accepted calibration passes StereoCalibration::Check.

#include "tests/fuzz/fuzz_util.h"
#include "vision/calibration_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  try {
    const StereoCalibration calibration = ParseStereoCalibration(fuzz::AsText(data, size), "fuzz");
    calibration.Check();
  } catch (const std::exception&) {
  }
  return 0;
}
