// Why `handfit fit` and `track` fit the hand's size by default (README, "Defaults"): at the marker
// noise of stereo triangulation, on hands a few per cent off the model's size, the size fitted to
// the markers gives keypoints far nearer the truth than the model's own size, and on a hand of
// exactly the model's size it costs little. At the paper's noise levels the fixed size can be the
// better one on hands near the model's size; the test prints those rows too.

#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/rng.h"
#include "fitter/fitter.h"
#include "hand/pose_io.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

// Per-axis sigma of the markers: about the rendered scenes' triangulation error (docs/vision.md:
// 0.3 mm RMS, at most 1.6 mm).
constexpr double kStereoNoiseMm = 0.5;

struct ScaleRow {
  double model_mm = 0.0;  // mean keypoint error with the model's size
  double auto_mm = 0.0;   // ... with the size fitted to the markers
};

// The nine gestures and 91 random poses of a hand `scale` times the model, random wrists, Gaussian
// marker noise of `sigma_mm`; mean keypoint error over the 21 keypoints and the 100 poses, mm.
ScaleRow Measure(const HandFitter& fitter, double scale, double sigma_mm) {
  HandScale hs;
  hs.uniform = scale;
  const HandModel hand(hs);
  Rng rng(7);
  std::vector<HandPose> poses;
  for (const std::string& g : GestureNames()) poses.push_back(LoadGesture(hand, g));
  while (poses.size() < 100) poses.push_back(SampleFingerPose(hand, rng));
  ScaleRow row;
  for (HandPose pose : poses) {
    pose.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    const HandKinematics truth = ForwardKinematics(hand, pose);
    MarkerSet markers = testing::MarkersOf(hand, pose);
    for (auto& p : markers.position_mm) {
      for (int c = 0; c < 3; ++c) (*p)[c] += sigma_mm * StandardNormal(rng);
    }
    FitOptions options;
    options.method = FitMethod::kRefined;
    const auto error = [&](const FitResult& fit) {
      double sum = 0.0;
      for (int k = 0; k < kNumKeypoints; ++k) sum += (fit.keypoints[k] - truth.keypoints[k]).norm();
      return sum / kNumKeypoints / static_cast<double>(poses.size());
    };
    row.model_mm += error(fitter.Fit(markers, options));
    options.auto_hand_scale = true;
    row.auto_mm += error(fitter.Fit(markers, options));
  }
  std::printf("hand %.2f x the model, noise %.1f mm: keypoint error %.2f mm at the model's size, %.2f mm fitted\n",
              scale, sigma_mm, row.model_mm, row.auto_mm);
  return row;
}

TEST(HandScaleDefault, FittedSizeWinsOnHandsOfOtherSizesAtStereoNoise) {
  const HandFitter fitter{HandModel()};
  for (double scale : {0.92, 1.08}) {
    const ScaleRow row = Measure(fitter, scale, kStereoNoiseMm);
    EXPECT_LT(row.auto_mm, 0.4 * row.model_mm) << "scale " << scale;
  }
  const ScaleRow same = Measure(fitter, 1.0, kStereoNoiseMm);
  EXPECT_LT(same.auto_mm, same.model_mm + 0.6) << "the model's own size";
}

TEST(HandScaleDefault, AtThePapersNoiseTheTradeTurnsNearTheModelsSize) {
  const HandFitter fitter{HandModel()};
  const ScaleRow same = Measure(fitter, 1.0, 5.0);
  const ScaleRow larger = Measure(fitter, 1.15, 5.0);
  // A hand of the model's size: the fixed size is better at 5 mm (the a-b distance, 50 mm, sets
  // the scale to about 8 %); 15 % off, the fitted size is.
  EXPECT_LT(same.model_mm, same.auto_mm);
  EXPECT_LT(larger.auto_mm, larger.model_mm);
}

}  // namespace
}  // namespace handfit
