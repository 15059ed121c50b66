// The fit does not depend on the frame the markers are given in: the same markers under any rigid
// motion give the same fit, moved (paper, exact and refined; generic starts from a fixed pose in
// the input frame, the naive baseline, and is not expected to).

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/rng.h"
#include "fitter/fitter.h"
#include "hand/pose_io.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

// Keypoints of the moved markers' fit, moved back, against the unmoved markers' fit.
constexpr double kKeypointTolMm = 1e-3;
constexpr int kMotionsPerGesture = 100;
constexpr int kRandomPoses = 200;

MarkerSet Moved(const MarkerSet& markers, const Eigen::Isometry3d& motion) {
  MarkerSet out = markers;
  for (auto& p : out.position_mm) {
    if (p) p = motion * *p;
  }
  return out;
}

// Largest distance between `reference`'s keypoints and `moved`'s moved back by `motion`, mm.
double KeypointDifferenceMm(const FitResult& reference, const FitResult& moved, const Eigen::Isometry3d& motion) {
  double worst = 0.0;
  for (int k = 0; k < kNumKeypoints; ++k) {
    worst = std::max(worst, (motion.inverse() * moved.keypoints[k] - reference.keypoints[k]).norm());
  }
  return worst;
}

FitOptions Options(FitMethod method) {
  FitOptions options;
  options.method = method;
  return options;
}

class RotationIndependence : public ::testing::TestWithParam<FitMethod> {};

TEST_P(RotationIndependence, GesturesUnderRandomRigidMotions) {
  const HandModel model;
  const HandFitter fitter(model);
  const FitOptions options = Options(GetParam());
  Rng rng(2101);
  for (const std::string& name : GestureNames()) {
    const MarkerSet markers = testing::MarkersOf(model, LoadGesture(model, name));
    const FitResult reference = fitter.Fit(markers, options);
    ASSERT_NE(reference.status, FitStatus::kFailed) << name << ": " << reference.message;
    for (int trial = 0; trial < kMotionsPerGesture; ++trial) {
      const Eigen::Isometry3d motion = testing::RandomWorldFromWrist(rng);
      const FitResult moved = fitter.Fit(Moved(markers, motion), options);
      ASSERT_EQ(moved.status, reference.status) << name << " motion " << trial << ": " << moved.message;
      ASSERT_LT(KeypointDifferenceMm(reference, moved, motion), kKeypointTolMm) << name << " motion " << trial;
      ASSERT_NEAR(moved.error_rate, reference.error_rate, 1e-6) << name << " motion " << trial;
    }
  }
}

TEST_P(RotationIndependence, RandomPosesUnderRandomRigidMotions) {
  const HandModel model;
  const HandFitter fitter(model);
  const FitOptions options = Options(GetParam());
  Rng rng(2102);
  for (int trial = 0; trial < kRandomPoses; ++trial) {
    const MarkerSet markers = testing::MarkersOf(model, testing::RandomPose(model, rng));
    const Eigen::Isometry3d motion = testing::RandomWorldFromWrist(rng);
    const FitResult reference = fitter.Fit(markers, options);
    const FitResult moved = fitter.Fit(Moved(markers, motion), options);
    ASSERT_EQ(moved.status, reference.status) << "pose " << trial << ": " << moved.message;
    ASSERT_LT(KeypointDifferenceMm(reference, moved, motion), kKeypointTolMm) << "pose " << trial;
  }
}

// Noisy markers too: the frame independence is a property of the method, not of exact markers.
TEST_P(RotationIndependence, NoisyGestureMarkers) {
  const HandModel model;
  const HandFitter fitter(model);
  const FitOptions options = Options(GetParam());
  Rng rng(2103);
  for (const std::string& name : GestureNames()) {
    const MarkerSet markers = testing::AddUniformNoise(testing::MarkersOf(model, LoadGesture(model, name)), 5.0, rng);
    const FitResult reference = fitter.Fit(markers, options);
    for (int trial = 0; trial < 10; ++trial) {
      const Eigen::Isometry3d motion = testing::RandomWorldFromWrist(rng);
      const FitResult moved = fitter.Fit(Moved(markers, motion), options);
      ASSERT_LT(KeypointDifferenceMm(reference, moved, motion), kKeypointTolMm) << name << " motion " << trial;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, RotationIndependence,
                         ::testing::Values(FitMethod::kPaper, FitMethod::kExact, FitMethod::kRefined),
                         [](const ::testing::TestParamInfo<FitMethod>& param_info) {
                           return FitMethodName(param_info.param);
                         });

// generic is the baseline without the paper, from a fixed start in the input frame: it is not
// rotation-independent, and stays so (docs/fitter.md).
TEST(RotationIndependence, GenericIsTheFixedStartBaseline) {
  const HandModel model;
  const HandFitter fitter(model);
  Rng rng(2104);
  const MarkerSet markers = testing::MarkersOf(model, LoadGesture(model, "fist"));
  const FitResult reference = fitter.Fit(markers, Options(FitMethod::kGeneric));
  double worst = 0.0;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d motion = testing::RandomWorldFromWrist(rng);
    worst = std::max(worst, KeypointDifferenceMm(
                                reference, fitter.Fit(Moved(markers, motion), Options(FitMethod::kGeneric)), motion));
  }
  EXPECT_GT(worst, 1.0);
}

}  // namespace
}  // namespace handfit
