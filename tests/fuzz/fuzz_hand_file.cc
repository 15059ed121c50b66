// The hand file reader (handfit.hand/1, hand/hand_file.h): an accepted file passes
// HandShape::Check, reads back from its own text (HandFileText) as the same file, and gives a
// model whose keypoints are finite.

#include "hand/hand_file.h"
#include "hand/kinematics.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace handfit;
  const std::optional<Json> json = fuzz::AsJson(data, size);
  if (!json) return 0;
  const auto file = fuzz::Accepted([&] { return HandFileFromJson(*json, "fuzz"); });
  if (!file) return 0;
  file->shape.Check();
  const HandFile again = HandFileFromJson(Json::parse(HandFileText(*file)), "fuzz text");
  FUZZ_EXPECT(again.shape == file->shape && again.name == file->name && again.side == file->side &&
              again.description == file->description && again.calibration == file->calibration);
  const HandKinematics k = ForwardKinematics(HandModel(file->shape, HandScale(), file->side), HandPose());
  for (const Eigen::Vector3d& p : k.keypoints) FUZZ_EXPECT(p.allFinite());
  return 0;
}
