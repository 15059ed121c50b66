// Markers that cannot be a hand in millimetres are refused before a fit, naming the likely units
// mistake; every real hand the fitter covers (scale 0.5-2, any pose, noise) passes.

#include "fitter/marker_plausibility.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "fitter/fitter.h"
#include "fitter/tracker.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

MarkerSet Scaled(const MarkerSet& m, double factor) {
  MarkerSet out = m;
  for (auto& p : out.position_mm)
    if (p) *p *= factor;
  return out;
}

MarkerSet ReferenceMarkers(uint64_t seed) {
  const HandModel model;
  Rng rng = RngForItem(seed, 0);
  return testing::MarkersOf(model, testing::RandomPose(model, rng));
}

TEST(ImplausibleMarkers, RealHandsOfEveryScaleAndNoisePass) {
  for (double scale : {0.5, 1.0, 2.0}) {
    HandScale s;
    s.uniform = scale;
    const HandModel scaled(s);
    for (uint64_t i = 0; i < 200; ++i) {
      Rng rng = RngForItem(11, i);
      const MarkerSet clean = testing::MarkersOf(scaled, testing::RandomPose(scaled, rng));
      const MarkerSet noisy = testing::AddUniformNoise(clean, 10.0, rng);
      ASSERT_EQ(ImplausibleMarkers(HandModel(), noisy), "") << "scale " << scale << " pose " << i;
      ASSERT_EQ(ImplausibleMarkers(scaled, noisy), "") << "scale " << scale << " pose " << i;
    }
  }
}

TEST(ImplausibleMarkers, NamesTheUnitsMistake) {
  const HandModel model;
  const MarkerSet mm = ReferenceMarkers(3);
  EXPECT_THAT(ImplausibleMarkers(model, Scaled(mm, 1e-3)), HasSubstr("metres written as mm"));
  EXPECT_THAT(ImplausibleMarkers(model, Scaled(mm, 0.03)), HasSubstr("centimetres written as mm"));
  EXPECT_THAT(ImplausibleMarkers(model, Scaled(mm, 30.0)), HasSubstr("labelled \"cm\""));
  EXPECT_THAT(ImplausibleMarkers(model, Scaled(mm, 1000.0)), HasSubstr("labelled \"m\""));
  MarkerSet far = mm;
  far.position_mm[kIndexTip] = Eigen::Vector3d(1e160, 0, 0);
  EXPECT_THAT(ImplausibleMarkers(model, far), HasSubstr("marker 'index' coordinate 0 is 1e+160 mm"));
}

TEST(ImplausibleMarkers, CoincidentAndMissingMarkersAreLeftToTheFit) {
  const HandModel model;
  MarkerSet m = ReferenceMarkers(4);
  m.position_mm[kPalmMarker] = m.position_mm[kWristMarker];
  EXPECT_EQ(ImplausibleMarkers(model, m), "");
  m.position_mm[kPalmMarker].reset();
  EXPECT_EQ(ImplausibleMarkers(model, m), "");
}

TEST(HandFitter, FailsOnMarkersAt1e300) {
  const HandFitter fitter{HandModel()};
  MarkerSet m = ReferenceMarkers(5);
  for (auto& p : m.position_mm) *p += Eigen::Vector3d(1e300, 0, 0);
  for (FitMethod method : {FitMethod::kPaper, FitMethod::kExact, FitMethod::kRefined, FitMethod::kGeneric}) {
    FitOptions options;
    options.method = method;
    const FitResult fit = fitter.Fit(m, options);
    EXPECT_EQ(fit.status, FitStatus::kFailed) << FitMethodName(method);
    EXPECT_THAT(fit.message, HasSubstr("farther than 1 km")) << FitMethodName(method);
  }
}

// An absurd frame in a track fails and restarts the track: it never enters the filter.
TEST(HandTracker, AnAbsurdFrameRestartsTheTrack) {
  const HandModel model;
  const HandFitter fitter{model};
  TrackerOptions options;
  options.fit.method = FitMethod::kRefined;
  options.marker_noise_mm = 1.0;
  HandTracker tracker(fitter, options);
  const MarkerSet good = ReferenceMarkers(6);
  EXPECT_NE(tracker.Track(good, nullptr).status, FitStatus::kFailed);
  EXPECT_NE(tracker.Track(good, nullptr).status, FitStatus::kFailed);
  const FitResult absurd = tracker.Track(Scaled(good, 1e150), nullptr);
  EXPECT_EQ(absurd.status, FitStatus::kFailed);
  EXPECT_TRUE(tracker.PoseCovariance().isZero()) << "the absurd frame left a filter state";
  const FitResult after = tracker.Track(good, nullptr);
  EXPECT_NE(after.status, FitStatus::kFailed);
  EXPECT_FALSE(after.pose_prior_used) << "the frame after a restart has no prediction";
}

TEST(TrackerOptions, RefusesNoiseTheFilterCannotHold) {
  TrackerOptions options;
  options.fit.method = FitMethod::kRefined;
  options.marker_noise_mm = 1e-6;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.marker_noise_mm = 1.0;
  options.motion.translation_mm = 1e6;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.motion.translation_mm = 5.0;
  options.acceleration.finger_deg = 1e-9;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
