// The MAP fit under a prior on the finger angles (FitOptions::finger_prior, docs/fitter.md
// "Finger prior") and the prior term of the least squares (ParameterPrior).

#include <algorithm>
#include <vector>

#include <gtest/gtest.h>

#include "core/units.h"
#include "fitter/fitter.h"
#include "fitter/refine.h"
#include "hand/pose_io.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

FingerPrior GesturePrior(const HandModel& model, double marker_noise_mm) {
  FingerPrior prior;
  for (const std::string& name : GestureNames()) {
    prior.templates.push_back(LoadGesture(model, name));
    prior.names.push_back(name);
  }
  prior.marker_noise_mm = marker_noise_mm;
  return prior;
}

FitOptions Refined(std::optional<FingerPrior> prior = std::nullopt) {
  FitOptions o;
  o.method = FitMethod::kRefined;
  o.finger_prior = std::move(prior);
  return o;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(ParameterPrior, AStrongPriorHoldsTheFingersAtItsMeanAndItsTermIsInTheCost) {
  const HandModel model;
  Rng rng(31);
  const HandPose truth = testing::RandomPose(model, rng);
  const MarkerSet markers = testing::MarkersOf(model, truth);
  std::array<Eigen::Vector3d, kNumMarkers> measured;
  std::array<bool, kNumMarkers> present;
  for (int i = 0; i < kNumMarkers; ++i) measured[i] = *markers.position_mm[i], present[i] = true;
  ParameterPrior prior;
  prior.mean = ToReduced(model, testing::RandomPose(model, rng));
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) prior.weight(i, i) = 1e6;  // mm/rad: the markers cannot move them
  RefineTerms terms;
  terms.prior = &prior;
  const ReducedPose start = ToReduced(model, truth);
  const LeastSquaresFit fit = RefineLeastSquares(model, measured, present, start, 200, terms);
  const auto limits = ReducedLimits(model);
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
    EXPECT_NEAR(fit.pose[i], std::clamp(prior.mean[i], limits[i].lower, limits[i].upper), 1e-3) << i;
  }
  // Without a prior the same start is the exact fit; with it the cost holds the prior's share.
  const LeastSquaresFit plain = RefineLeastSquares(model, measured, present, start, 200);
  EXPECT_LT(plain.final_cost, 1e-8);
  EXPECT_GT(fit.final_cost, prior.Cost(fit.pose) - 1e-9);
}

TEST(FingerPrior, CleanMarkersOfAPoseFarFromEveryTemplateGiveTheRefinedFit) {
  const HandModel model;
  const HandFitter fitter(model);
  const FingerPrior prior = GesturePrior(model, 0.5);
  int uniform = 0;
  for (int trial = 0; trial < 20; ++trial) {
    Rng rng = RngForItem(41, static_cast<uint64_t>(trial));
    const HandPose truth = testing::RandomPose(model, rng);
    const MarkerSet markers = testing::MarkersOf(model, truth);
    const FitResult plain = fitter.Fit(markers, Refined());
    const FitResult map = fitter.Fit(markers, Refined(prior));
    ASSERT_TRUE(map.prior_used);
    if (map.prior_template >= 0) continue;  // a random pose may lie near a template
    ++uniform;
    EXPECT_EQ(map.pose.q, plain.pose.q) << trial;
    EXPECT_NE(map.message.find("finger prior: none of the templates"), std::string::npos) << map.message;
  }
  EXPECT_GE(uniform, 18);
}

TEST(FingerPrior, NoisyMarkersOfAGestureAreFittedWithItsTemplateAndFarSmallerErrors) {
  const HandModel model;
  const HandFitter fitter(model);
  constexpr double kLevelMm = 7.5;
  const FingerPrior prior = GesturePrior(model, kLevelMm / std::sqrt(3.0));
  std::vector<double> plain_finger, map_finger, plain_wrist, map_wrist;
  int right_template = 0;
  const int trials = 90;
  for (int trial = 0; trial < trials; ++trial) {
    Rng rng = RngForItem(43, static_cast<uint64_t>(trial));
    const int g = trial % static_cast<int>(prior.templates.size());
    HandPose truth = prior.templates[static_cast<size_t>(g)];
    truth.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    const MarkerSet noisy = testing::AddUniformNoise(testing::MarkersOf(model, truth), kLevelMm, rng);
    const FitResult plain = fitter.Fit(noisy, Refined());
    const FitResult map = fitter.Fit(noisy, Refined(prior));
    right_template += map.prior_template == g ? 1 : 0;
    plain_finger.push_back(testing::MaxFingerAngleErrorRad(truth, plain.pose));
    map_finger.push_back(testing::MaxFingerAngleErrorRad(truth, map.pose));
    plain_wrist.push_back(testing::WristRotationErrorRad(truth, plain.pose));
    map_wrist.push_back(testing::WristRotationErrorRad(truth, map.pose));
  }
  EXPECT_GE(right_template, trials - 2);
  // Measured at seed 43: finger max error median 22.1 -> 6.9 deg, wrist 9.2 -> 5.7 deg; 90 / 90 right.
  EXPECT_LT(Median(map_finger), 0.5 * Median(plain_finger));
  EXPECT_LT(Median(map_wrist), 0.75 * Median(plain_wrist));
}

// "clamped: index ring" out of a fit message, or "".
std::string ClampedPart(const std::string& message) {
  const size_t at = message.find("clamped:");
  if (at == std::string::npos) return "";
  return message.substr(at, message.find(';', at) - at);
}

TEST(FingerPrior, ClampedIsJudgedOnTheMarkersNotOnThePriorsPull) {
  // The prior moves tips off their markers on purpose; "clamped" (a tip outside the reachable
  // region) must be the same as refined's on the same markers.
  const HandModel model;
  const HandFitter fitter(model);
  constexpr double kLevelMm = 7.5;
  const FingerPrior prior = GesturePrior(model, kLevelMm / std::sqrt(3.0));
  int clamped = 0;
  for (int trial = 0; trial < 45; ++trial) {
    Rng rng = RngForItem(53, static_cast<uint64_t>(trial));
    HandPose truth = prior.templates[static_cast<size_t>(trial) % prior.templates.size()];
    truth.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    const MarkerSet noisy = testing::AddUniformNoise(testing::MarkersOf(model, truth), kLevelMm, rng);
    const FitResult plain = fitter.Fit(noisy, Refined());
    const FitResult map = fitter.Fit(noisy, Refined(prior));
    EXPECT_EQ(map.status, plain.status) << trial << ": " << map.message << " / " << plain.message;
    EXPECT_EQ(ClampedPart(map.message), ClampedPart(plain.message)) << trial;
    clamped += plain.status == FitStatus::kClamped ? 1 : 0;
  }
  EXPECT_GT(clamped, 0);  // the check had something to compare
}

TEST(FingerPrior, BadPriorsAndMethodsAreRefusedNamingTheValue) {
  const HandModel model;
  const HandFitter fitter(model);
  const MarkerSet markers = testing::MarkersOf(model, LoadGesture(model, "fist"));
  auto message = [&](const FitOptions& o) {
    try {
      fitter.Fit(markers, o);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  FitOptions exact = Refined(GesturePrior(model, 1.0));
  exact.method = FitMethod::kExact;
  EXPECT_NE(message(exact).find("needs method 'refined', not 'exact'"), std::string::npos) << message(exact);
  FingerPrior p = GesturePrior(model, 1.0);
  p.sigma_deg = 0;
  EXPECT_NE(message(Refined(p)).find("sigma 0 deg"), std::string::npos) << message(Refined(p));
  p = GesturePrior(model, 1.0);
  p.marker_noise_mm = std::nan("");
  EXPECT_NE(message(Refined(p)).find("marker noise nan mm"), std::string::npos) << message(Refined(p));
  p = GesturePrior(model, 1.0);
  p.names.pop_back();
  EXPECT_NE(message(Refined(p)).find("8 names for 9 templates"), std::string::npos) << message(Refined(p));
  p = GesturePrior(model, 1.0);
  p.uniform_weight = 1.0;
  EXPECT_NE(message(Refined(p)).find("uniform weight 1"), std::string::npos) << message(Refined(p));
  p.templates.clear();
  p.names.clear();
  EXPECT_NE(message(Refined(p)).find("no template poses"), std::string::npos) << message(Refined(p));
}

TEST(FingerPrior, ATemplateThatBreaksAConstraintIsRefusedByName) {
  const HandModel model;
  const HandFitter fitter(model);
  FingerPrior prior = GesturePrior(model, 1.0);
  prior.templates[3][kRingDip] += DegToRad(20);  // DIP = 2/3 PIP no longer holds
  try {
    fitter.Fit(testing::MarkersOf(model, LoadGesture(model, "fist")), Refined(prior));
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("finger prior: template '" + prior.names[3] + "': ring_dip"),
              std::string::npos)
        << e.what();
  }
}

TEST(FingerPrior, AScaledHandIsTheUnitHandScaledWithItsStatedNoise) {
  // The same noisy markers and noise, once for the unit hand and once scaled by 1.2 about the
  // origin with --hand-scale 1.2: the angles and the component must be the same.
  const HandModel model;
  const HandFitter fitter(model);
  constexpr double kScale = 1.2, kLevelMm = 5.0;
  int templates_chosen = 0;
  for (int trial = 0; trial < 9; ++trial) {
    Rng rng = RngForItem(47, static_cast<uint64_t>(trial));
    HandPose truth = LoadGesture(model, GestureNames()[static_cast<size_t>(trial)]);
    truth.SetWorldFromWrist(testing::RandomWorldFromWrist(rng));
    const MarkerSet unit = testing::AddUniformNoise(testing::MarkersOf(model, truth), kLevelMm, rng);
    MarkerSet scaled = unit;
    for (auto& p : scaled.position_mm) *p *= kScale;
    const FitResult a = fitter.Fit(unit, Refined(GesturePrior(model, kLevelMm / std::sqrt(3.0))));
    FitOptions o = Refined(GesturePrior(model, kScale * kLevelMm / std::sqrt(3.0)));
    o.hand_scale = kScale;
    const FitResult b = fitter.Fit(scaled, o);
    EXPECT_EQ(a.prior_template, b.prior_template) << trial;
    templates_chosen += a.prior_template >= 0 ? 1 : 0;
    for (int dof = kWristRx; dof < kNumDofs; ++dof) EXPECT_NEAR(a.pose[dof], b.pose[dof], 1e-9) << trial << " " << dof;
  }
  EXPECT_EQ(templates_chosen, 9);
}

TEST(FingerPrior, TheResultJsonNamesTheComponent) {
  const HandModel model;
  const HandFitter fitter(model);
  HandPose truth = LoadGesture(model, "victory");
  const FitResult r = fitter.Fit(testing::MarkersOf(model, truth), Refined(GesturePrior(model, 1.0)));
  const Json j = FitResultToJson(r);
  ASSERT_TRUE(j.contains("finger_prior")) << j.dump();
  EXPECT_EQ(j.at("finger_prior").at("template"), 7);  // GestureNames() order
  EXPECT_NE(r.message.find("finger prior: template victory"), std::string::npos) << r.message;
  ASSERT_FALSE(r.step_names.empty());
  EXPECT_EQ(r.step_names.back(), "prior");  // E(j) after the MAP step too
  EXPECT_FALSE(FitResultToJson(fitter.Fit(testing::MarkersOf(model, truth), Refined())).contains("finger_prior"));
}

}  // namespace
}  // namespace handfit
