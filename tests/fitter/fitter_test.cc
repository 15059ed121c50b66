#include "fitter/fitter.h"

#include <cstdio>

#include <gtest/gtest.h>

#include "hand/pose_io.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

using testing::MarkersOf;
using testing::MaxFingerAngleErrorRad;
using testing::RandomPose;
using testing::WristRotationErrorRad;

constexpr double kAngleTolRad = DegToRad(0.1);
constexpr double kTranslationTolMm = 0.1;
constexpr double kErrorRateTol = 1e-4;
constexpr int kNumRandomPoses = 1000;

const HandFitter& DefaultFitter() {
  static const HandFitter* fitter = new HandFitter(HandModel());
  return *fitter;
}

void ExpectRecovers(FitMethod method, const HandPose& truth, const std::string& label) {
  const HandModel& model = DefaultFitter().model();
  FitOptions options;
  options.method = method;
  const FitResult r = DefaultFitter().Fit(MarkersOf(model, truth), options);
  ASSERT_TRUE(r.status == FitStatus::kOk || r.status == FitStatus::kClamped) << label << ": " << r.Summary();
  EXPECT_LT(r.error_rate, kErrorRateTol) << label << ": " << r.Summary();
  EXPECT_LT(WristRotationErrorRad(r.pose, truth), kAngleTolRad) << label;
  EXPECT_LT((r.pose.WorldFromWrist().translation() - truth.WorldFromWrist().translation()).norm(), kTranslationTolMm)
      << label;
  for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) {
    ASSERT_NEAR(r.pose[dof], truth[dof], kAngleTolRad) << label << " " << DofNames()[dof] << " " << r.Summary();
  }
}

TEST(HandFitter, ExactRecoversRandomPoses) {
  const HandModel& model = DefaultFitter().model();
  for (int i = 0; i < kNumRandomPoses; ++i) {
    Rng rng = RngForItem(101, static_cast<uint64_t>(i));
    ExpectRecovers(FitMethod::kExact, RandomPose(model, rng), "pose " + std::to_string(i));
    if (HasFatalFailure()) return;
  }
}

TEST(HandFitter, RefinedRecoversRandomPoses) {
  const HandModel& model = DefaultFitter().model();
  for (int i = 0; i < kNumRandomPoses; ++i) {
    Rng rng = RngForItem(101, static_cast<uint64_t>(i));
    ExpectRecovers(FitMethod::kRefined, RandomPose(model, rng), "pose " + std::to_string(i));
    if (HasFatalFailure()) return;
  }
}

TEST(HandFitter, ExactAndRefinedRecoverEveryGesture) {
  const HandModel& model = DefaultFitter().model();
  Rng rng(7);
  for (const std::string& name : GestureNames()) {
    HandPose pose = LoadGesture(model, name);
    pose.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    ExpectRecovers(FitMethod::kExact, pose, name);
    ExpectRecovers(FitMethod::kRefined, pose, name);
  }
}

TEST(HandFitter, PaperAccuracyOnNoiseFreePoses) {
  const HandModel& model = DefaultFitter().model();
  FitOptions options;
  options.method = FitMethod::kPaper;
  double sum_wrist = 0, max_wrist = 0, sum_finger = 0, sum_e = 0;
  constexpr int kN = 300;
  for (int i = 0; i < kN; ++i) {
    Rng rng = RngForItem(101, static_cast<uint64_t>(i));
    const HandPose truth = RandomPose(model, rng);
    const FitResult r = DefaultFitter().Fit(MarkersOf(model, truth), options);
    const double w = RadToDeg(WristRotationErrorRad(r.pose, truth));
    sum_wrist += w;
    max_wrist = std::max(max_wrist, w);
    sum_finger += RadToDeg(MaxFingerAngleErrorRad(r.pose, truth));
    sum_e += r.error_rate;
  }
  std::printf("paper, noise-free: mean wrist error %.3f deg (max %.3f), mean max-finger error %.3f deg, mean E %.5f\n",
              sum_wrist / kN, max_wrist, sum_finger / kN, sum_e / kN);
}

}  // namespace
}  // namespace handfit

namespace handfit {
namespace {

TEST(HandFitter, PaperOnGestures) {
  const HandModel& model = DefaultFitter().model();
  FitOptions options;
  options.method = FitMethod::kPaper;
  Rng rng(7);
  for (const std::string& name : GestureNames()) {
    HandPose pose = LoadGesture(model, name);
    pose.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    const FitResult r = DefaultFitter().Fit(MarkersOf(model, pose), options);
    std::printf("paper %-10s wrist %.3f deg  fingers max %.3f deg  E %.5f  %s\n", name.c_str(),
                RadToDeg(WristRotationErrorRad(r.pose, pose)), RadToDeg(MaxFingerAngleErrorRad(r.pose, pose)),
                r.error_rate, r.Summary().c_str());
    for (size_t k = 0; k < r.error_rate_per_step.size(); ++k) std::printf("   %s %.4f\n", r.step_names[k].c_str(), r.error_rate_per_step[k]);
  }
}

}  // namespace
}  // namespace handfit

namespace handfit {
namespace {

MarkerSet VictoryMarkers(double scale = 1.0) {
  HandScale hs;
  hs.uniform = scale;
  const HandModel model(hs);
  Rng rng(21);
  HandPose pose = LoadGesture(model, "victory");
  pose.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
  return MarkersOf(model, pose);
}

TEST(HandFitter, MissingTipFitsTheRestAndSaysSo) {
  MarkerSet m = VictoryMarkers();
  m.position_mm[kRingTip].reset();
  for (FitMethod method : kAllFitMethods) {
    FitOptions o;
    o.method = method;
    const FitResult r = DefaultFitter().Fit(m, o);
    EXPECT_EQ(r.status, FitStatus::kPartial) << r.Summary();
    EXPECT_NE(r.message.find("ring"), std::string::npos) << r.message;
    EXPECT_TRUE(r.pose.AllFinite());
    if (method == FitMethod::kExact || method == FitMethod::kRefined) {
      EXPECT_LT(r.error_rate, kErrorRateTol);
    }
  }
}

TEST(HandFitter, NonFiniteMarkerIsTreatedAsMissing) {
  MarkerSet m = VictoryMarkers();
  m.position_mm[kThumbTip] = Eigen::Vector3d(std::nan(""), 0, 0);
  const FitResult r = DefaultFitter().Fit(m, FitOptions());
  EXPECT_EQ(r.status, FitStatus::kPartial);
  EXPECT_NE(r.message.find("thumb"), std::string::npos);
  EXPECT_TRUE(r.pose.AllFinite());
}

TEST(HandFitter, RefusesWithoutWristPalmOrMiddle) {
  for (int id : {kWristMarker, kPalmMarker, kMiddleTip}) {
    MarkerSet m = VictoryMarkers();
    m.position_mm[id].reset();
    const FitResult r = DefaultFitter().Fit(m, FitOptions());
    EXPECT_EQ(r.status, FitStatus::kFailed);
    EXPECT_NE(r.message.find(MarkerNames()[id]), std::string::npos) << r.message;
    EXPECT_TRUE(r.pose.AllFinite());
    const Json j = FitResultToJson(r);
    EXPECT_EQ(j.dump().find("NaN"), std::string::npos);
  }
}

TEST(HandFitter, DegenerateMarkersFail) {
  MarkerSet m = VictoryMarkers();
  m.position_mm[kPalmMarker] = m.position_mm[kWristMarker];
  EXPECT_EQ(DefaultFitter().Fit(m, FitOptions()).status, FitStatus::kFailed);
  MarkerSet c = VictoryMarkers();
  const Eigen::Vector3d a = *c.position_mm[kWristMarker], b = *c.position_mm[kPalmMarker];
  c.position_mm[kMiddleTip] = a + 3.0 * (b - a);  // on the wrist-palm line
  const FitResult r = DefaultFitter().Fit(c, FitOptions());
  EXPECT_EQ(r.status, FitStatus::kFailed);
  EXPECT_NE(r.message.find("collinear"), std::string::npos) << r.message;
}

TEST(HandFitter, UnreachableTipsAreClampedNeverNaN) {
  MarkerSet m = VictoryMarkers();
  *m.position_mm[kIndexTip] += Eigen::Vector3d(400, -300, 250);
  for (FitMethod method : kAllFitMethods) {
    FitOptions o;
    o.method = method;
    const FitResult r = DefaultFitter().Fit(m, o);
    EXPECT_EQ(r.status, FitStatus::kClamped) << FitMethodName(method) << " " << r.Summary();
    EXPECT_TRUE(r.pose.AllFinite());
    EXPECT_TRUE(IsWithinLimits(DefaultFitter().model(), r.pose, 1e-6)) << FitMethodName(method);
  }
}

TEST(HandFitter, HandScaleExplicitAndAuto) {
  const MarkerSet m = VictoryMarkers(1.15);
  FitOptions o;
  o.hand_scale = 1.15;
  FitResult r = DefaultFitter().Fit(m, o);
  EXPECT_LT(r.error_rate, kErrorRateTol) << r.Summary();
  EXPECT_DOUBLE_EQ(r.hand_scale, 1.15);
  o.hand_scale.reset();
  o.auto_hand_scale = true;
  r = DefaultFitter().Fit(m, o);
  EXPECT_NEAR(r.hand_scale, 1.15, 1e-9);
  EXPECT_LT(r.error_rate, kErrorRateTol) << r.Summary();
  FitOptions bad;
  bad.hand_scale = 3.0;
  EXPECT_THROW(DefaultFitter().Fit(m, bad), std::invalid_argument);
  bad.hand_scale = std::nan("");
  EXPECT_THROW(DefaultFitter().Fit(m, bad), std::invalid_argument);
}

TEST(HandFitter, ErrorRateIsRecordedPerStepAndReachesZero) {
  const FitResult r = DefaultFitter().Fit(VictoryMarkers(), FitOptions());
  ASSERT_EQ(r.error_rate_per_step.size(), r.step_names.size());
  ASSERT_GE(r.error_rate_per_step.size(), 4u);
  EXPECT_EQ(r.step_names.front(), "wrist");
  EXPECT_LT(r.error_rate_per_step.back(), kErrorRateTol);
  EXPECT_GT(r.error_rate_per_step.front(), r.error_rate_per_step.back());
  const Json j = FitResultToJson(r);
  EXPECT_EQ(j["angles_deg"].size(), 24u);
  EXPECT_EQ(j["status"], "ok");
}

// E(j) is computed through the fitter's own tip-marker chains (not a full forward kinematics
// per step): the last step's pose is the result, so its E must equal the result's E, which
// comes from ForwardKinematics' marker sites.
TEST(HandFitter, StepErrorRatesAgreeWithForwardKinematics) {
  constexpr double kAgreementTol = 1e-12;
  const HandFitter& fitter = DefaultFitter();
  Rng rng(77);
  for (int trial = 0; trial < 50; ++trial) {
    const HandPose truth = testing::RandomPose(fitter.model(), rng);
    const MarkerSet noisy = testing::AddUniformNoise(testing::MarkersOf(fitter.model(), truth), 5.0, rng);
    for (FitMethod method : {FitMethod::kPaper, FitMethod::kExact, FitMethod::kRefined}) {
      FitOptions options;
      options.method = method;
      const FitResult r = fitter.Fit(noisy, options);
      ASSERT_FALSE(r.error_rate_per_step.empty());
      EXPECT_NEAR(r.error_rate_per_step.back(), r.error_rate, kAgreementTol) << FitMethodName(method) << " " << trial;
    }
  }
}

TEST(FitMethod, Names) {
  for (FitMethod m : kAllFitMethods) EXPECT_EQ(FitMethodFromName(FitMethodName(m)), m);
  EXPECT_THROW(FitMethodFromName("magic"), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
