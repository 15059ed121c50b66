// Left hands (hand/handedness.h) through the fitter: a left hand is fitted as the mirror image of the
// right hand, so the mirrored markers of a right hand fitted as a left hand give the mirrored fit,
// for every method, one-view rays and tracking; and the fitted scale (FitOptions::auto_hand_scale).

#include <cmath>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "fitter/tracker.h"
#include "hand/hand_shape_sampler.h"
#include "tests/fitter/fit_test_util.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

constexpr double kMirrorTolMm = 1e-6;  // a left fit is the right fit mirrored: only rounding may differ

void ExpectMirrored(const FitResult& right, const FitResult& left, const HandModel& left_model) {
  ASSERT_EQ(left.status, right.status) << left.message;
  EXPECT_EQ(left.message, right.message);
  for (int k = 0; k < kNumKeypoints; ++k) {
    ASSERT_THAT(left.keypoints[k], EigenNear(MirrorPoint(right.keypoints[k]), kMirrorTolMm)) << k;
  }
  for (int m = 0; m < kNumMarkers; ++m) {
    ASSERT_THAT(left.fitted_markers[m], EigenNear(MirrorPoint(right.fitted_markers[m]), kMirrorTolMm)) << m;
  }
  for (int d = kThumbCmcRot; d < kNumDofs; ++d) ASSERT_EQ(left.pose[d], right.pose[d]) << DofNames()[d];
  // The left fit is consistent with the left model's own kinematics.
  HandPose unit = left.pose;
  const double s = left.hand_scale / left_model.scale().uniform;
  for (int d = kWristTx; d <= kWristTz; ++d) unit[d] /= s;
  const HandKinematics kin = ForwardKinematics(left_model, unit);
  for (int k = 0; k < kNumKeypoints; ++k) ASSERT_THAT(kin.keypoints[k] * s, EigenNear(left.keypoints[k], 1e-6)) << k;
}

class MirroredMarkers : public ::testing::TestWithParam<FitMethod> {};

TEST_P(MirroredMarkers, GiveTheMirroredFit) {
  Rng rng(31);
  const HandShape shape = SampleHandShape(rng).shape;
  const HandModel right(shape), left(shape, HandScale(), Side::kLeft);
  const HandFitter right_fitter(right), left_fitter(left);
  FitOptions options;
  options.method = GetParam();
  for (int trial = 0; trial < 20; ++trial) {
    const HandPose pose = testing::RandomPose(right, rng);
    const MarkerSet markers = testing::AddUniformNoise(testing::MarkersOf(right, pose), trial % 2 ? 4.0 : 0.0, rng);
    options.auto_hand_scale = trial % 4 == 3;
    ExpectMirrored(right_fitter.Fit(markers, options), left_fitter.Fit(MirrorMarkers(markers), options), left);
  }
}

INSTANTIATE_TEST_SUITE_P(EveryMethod, MirroredMarkers,
                         ::testing::Values(FitMethod::kPaper, FitMethod::kExact, FitMethod::kRefined,
                                           FitMethod::kGeneric),
                         [](const ::testing::TestParamInfo<FitMethod>& param_info) {
                           return FitMethodName(param_info.param);
                         });

// A left hand's own markers (its kinematics) are fitted exactly by the left model, and not by the
// right one.
TEST(LeftHand, OwnMarkersFitExactly) {
  Rng rng(8);
  const HandModel left(HandShape::Default(), HandScale(), Side::kLeft);
  const HandFitter fitter(left), wrong{HandModel()};
  FitOptions options;
  options.method = FitMethod::kRefined;
  double worst_left = 0, best_wrong = 1e9;
  for (int trial = 0; trial < 20; ++trial) {
    const HandPose pose = testing::RandomPose(left, rng);
    const HandKinematics kin = ForwardKinematics(left, pose);
    const FitResult fit = fitter.Fit(testing::MarkersOf(left, pose), options);
    for (int k = 0; k < kNumKeypoints; ++k)
      worst_left = std::max(worst_left, (fit.keypoints[k] - kin.keypoints[k]).norm());
    const FitResult as_right = wrong.Fit(testing::MarkersOf(left, pose), options);
    best_wrong = std::min(best_wrong, as_right.error_rate);
  }
  EXPECT_LT(worst_left, 1e-3);
  EXPECT_GT(best_wrong, 0.01);  // a right hand cannot reach a left hand's markers
}

TEST(LeftHand, RaysAndTrackingAreMirrored) {
  Rng rng(12);
  const HandModel right, left(HandShape::Default(), HandScale(), Side::kLeft);
  const HandFitter right_fitter(right), left_fitter(left);
  TrackerOptions options;
  options.fit.method = FitMethod::kRefined;
  options.marker_noise_mm = 2.0;
  HandTracker right_tracker(right_fitter, options), left_tracker(left_fitter, options);
  HandPose pose = testing::RandomPose(right, rng);
  for (int frame = 0; frame < 15; ++frame) {
    pose[kIndexMcpFlex] = std::clamp(pose[kIndexMcpFlex] + 0.05, 0.0, 1.5);
    pose[kWristRz] += 0.02;
    MarkerObservations obs;
    obs.points = testing::AddUniformNoise(testing::MarkersOf(right, pose), 2.0, rng);
    if (frame % 3 == 0) {  // the ring marker seen in one view: its ray from a camera 400 mm away
      const Eigen::Vector3d centre = *obs.points.position_mm[kRingTip];
      MarkerRay ray;
      ray.origin_mm = centre + Eigen::Vector3d(30, -20, -400);
      ray.direction = (centre - ray.origin_mm).normalized();
      obs.rays[kRingTip] = ray;
      obs.points.position_mm[kRingTip].reset();
    }
    const FitResult r = right_tracker.Track(obs);
    const FitResult l = left_tracker.Track(MirrorObservations(obs));
    for (int k = 0; k < kNumKeypoints; ++k) {
      ASSERT_THAT(l.keypoints[k], EigenNear(MirrorPoint(r.keypoints[k]), kMirrorTolMm)) << "frame " << frame;
    }
  }
}

// The scale fitted with the pose recovers a uniformly scaled hand exactly from noise-free markers
// (the a-b distance alone would too; a hand with other proportions is where they differ), and a
// hand in metres is refused with the likely mistake named.
TEST(FittedHandScale, RecoversScaledHandsAndRefusesOtherUnits) {
  Rng rng(4);
  const HandFitter fitter{HandModel()};
  FitOptions options;
  options.method = FitMethod::kRefined;
  options.auto_hand_scale = true;
  for (double scale : {0.8, 1.0, 1.15, 1.3}) {
    HandScale hs;
    hs.uniform = scale;
    const HandModel big(hs);
    const HandPose pose = testing::RandomPose(big, rng);
    const FitResult fit = fitter.Fit(testing::MarkersOf(big, pose), options);
    EXPECT_NEAR(fit.hand_scale, scale, 1e-6) << fit.message;
    EXPECT_LT(fit.error_rate, 1e-6);
  }
  const HandPose pose = testing::RandomPose(HandModel(), rng);
  MarkerSet metres = testing::MarkersOf(HandModel(), pose);
  for (auto& p : metres.position_mm) *p /= 1000.0;
  const FitResult fit = fitter.Fit(metres, options);
  EXPECT_EQ(fit.status, FitStatus::kFailed);
  EXPECT_THAT(fit.message, HasSubstr("markers in metres written as mm?"));
}

// On sampled hands (other proportions) the fitted scale is the least-squares one: its marker cost is
// never above the a-b ratio's (from which it starts), and its keypoints are no worse on average. With
// noise-free markers of 21 coordinates for 21 unknowns it moves only where the ratio's hand cannot
// reach its markers.
TEST(FittedHandScale, NeverFitsWorseThanTheWristPalmRatio) {
  Rng rng(6);
  const HandFitter fitter{HandModel()};
  FitOptions fitted;
  fitted.method = FitMethod::kRefined;
  fitted.auto_hand_scale = true;
  FitOptions ratio = fitted;
  ratio.auto_hand_scale = false;
  double error_fitted = 0, error_ratio = 0;
  int moved = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const HandModel hand(SampleHandShape(rng).shape);
    const HandPose pose = testing::RandomPose(hand, rng);
    const MarkerSet markers = testing::MarkersOf(hand, pose);
    ratio.hand_scale = EstimateHandScale(fitter.model(), markers).value();
    const HandKinematics kin = ForwardKinematics(hand, pose);
    const FitResult a = fitter.Fit(markers, fitted), b = fitter.Fit(markers, ratio);
    double cost_a = 0, cost_b = 0;
    for (int m = 0; m < kNumMarkers; ++m) {
      cost_a += (a.fitted_markers[m] - *markers.position_mm[m]).squaredNorm();
      cost_b += (b.fitted_markers[m] - *markers.position_mm[m]).squaredNorm();
    }
    EXPECT_LE(cost_a, cost_b + 1e-6) << "trial " << trial;
    moved += std::abs(a.hand_scale - b.hand_scale) > 1e-3;
    for (int k = 0; k < kNumKeypoints; ++k) {
      error_fitted += (a.keypoints[k] - kin.keypoints[k]).norm();
      error_ratio += (b.keypoints[k] - kin.keypoints[k]).norm();
    }
  }
  EXPECT_GE(moved, 3);
  EXPECT_LE(error_fitted, error_ratio);
}

}  // namespace
}  // namespace handfit
