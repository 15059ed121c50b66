// The calibration reader (OpenCV FileStorage YAML or JSON with cv::stereoCalibrate names,
// vision/calibration_io.h): an accepted calibration passes StereoCalibration::Check, and an
// OpenCV error never escapes as its raw cv::Exception.

#include "tests/fuzz/fuzz_util.h"
#include "vision/calibration_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const auto calibration = fuzz::Accepted([&] { return ParseStereoCalibration(fuzz::AsText(data, size), "fuzz"); });
  if (calibration) calibration->Check();
  return 0;
}
