#include "fitter/solution_functions.h"

#include <cstdio>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/units.h"
#include "hand/kinematics.h"

namespace handfit {
namespace {

constexpr double kExactTolRad = 1e-9;
// Paper §4.2: mean absolute error about 1.5 deg, max about 3 deg. With the coefficients
// refined for the recovered angles (L_128, near minimax) our grid gives mean 1.45 deg and max
// 3.93 deg for the tip marker chain (printed; least squares gave 1.13 / 6.76, L_32 1.43 / 4.07;
// the paper's polynomial forms cannot reach 3 deg on the closed grid, docs/fitter.md). Bounds =
// measured x 1.1, rounded up: they catch a regression of the fit.
constexpr double kRegressionMeanBoundDeg = 1.6;
constexpr double kRegressionMaxBoundDeg = 4.4;
// Every finger's max error; the thumb's range is half the others' (measured 2.94 deg).
constexpr double kRegressionThumbMaxBoundDeg = 3.3;

std::array<double, 3> Flex(const HandModel& model, Finger f, double t2, double t3) {
  return {t2, t3, f == Finger::kThumb ? 0.0 : model.constraints().dip_from_pip * t3};
}

TEST(SolutionFunctions, RegressionIkReproducesThePapersOrderOfAccuracy) {
  const HandModel model;
  const SolutionFunctions sf = SolutionFunctions::Fit(model);
  const RegressionAccuracy acc = EvaluateRegressionIk(model, sf, 1.0);
  std::printf("regression IK over the Sec. 4.2 grid (1 deg): mean abs error %.3f deg, max %.3f deg (paper: ~1.5, ~3)\n",
              acc.mean_abs_error_deg, acc.max_abs_error_deg);
  for (Finger f : kAllFingers) {
    std::printf("  %-7s mean %.3f deg  max %.3f deg\n", FingerName(f).c_str(), acc.finger_mean_deg[FingerIndex(f)],
                acc.finger_max_deg[FingerIndex(f)]);
  }
  EXPECT_LT(acc.mean_abs_error_deg, kRegressionMeanBoundDeg);
  EXPECT_LT(acc.max_abs_error_deg, kRegressionMaxBoundDeg);
  EXPECT_LT(acc.finger_max_deg[FingerIndex(Finger::kThumb)], kRegressionThumbMaxBoundDeg);
  EXPECT_GT(acc.mean_abs_error_deg, 0.0);  // it is a regression, not an exact inverse
}

// The refinement moves Eq. (8)'s A, B, C; Eq. (7)'s c, e, f follow, so Eq. (7) -> (8) still
// holds exactly.
TEST(SolutionFunctions, CoefficientsAreConsistentWithEquationEight) {
  const SolutionFunctions sf = SolutionFunctions::Fit(HandModel());
  for (Finger f : kAllFingers) {
    const FingerSolutionFunction& s = sf.finger(f);
    const auto& [a, b, c, d, e, ff] = s.r_coeffs;
    const double m = s.line_m, k = s.line_k;
    EXPECT_NEAR(s.r_quadratic[0], a * m * m + b * m + c, 1e-9) << FingerName(f);
    EXPECT_NEAR(s.r_quadratic[1], 2 * a * m * k + b * k + d * m + e, 1e-9) << FingerName(f);
    EXPECT_NEAR(s.r_quadratic[2], a * k * k + d * k + ff, 1e-9) << FingerName(f);
  }
}

// HandFitter's source of coefficients: the shipped asset for the default hand (also uniformly
// scaled), a fresh fit for a hand whose finger proportions differ.
TEST(SolutionFunctions, ForModelUsesTheShippedAssetOnlyForMatchingHands) {
  const HandModel model;
  const SolutionFunctions fresh = SolutionFunctions::Fit(model);
  EXPECT_TRUE(fresh.FitsModel(model));
  EXPECT_EQ(SolutionFunctions::ForModel(model).ToJson().dump(), fresh.ToJson().dump());
  HandScale uniform;
  uniform.uniform = 1.2;
  EXPECT_TRUE(fresh.FitsModel(HandModel(uniform)));
  HandScale long_index;
  long_index.finger[FingerIndex(Finger::kIndex)] = 1.1;
  const HandModel other(long_index);
  EXPECT_FALSE(fresh.FitsModel(other));
  const SolutionFunctions for_other = SolutionFunctions::ForModel(other);
  EXPECT_TRUE(for_other.FitsModel(other));
  EXPECT_NE(for_other.finger(Finger::kIndex).eta_coeffs, fresh.finger(Finger::kIndex).eta_coeffs);
  const RegressionAccuracy acc = EvaluateRegressionIk(other, for_other, 1.0);
  EXPECT_LT(acc.max_abs_error_deg, kRegressionMaxBoundDeg);
}

TEST(ExactPlanarIk, RecoversEveryGridAngleToMachinePrecision) {
  const HandModel model;
  for (Finger f : kAllFingers) {
    const double t2_max = f == Finger::kThumb ? 45.0 : 90.0;
    for (double t2 = 0; t2 <= t2_max; t2 += 2.5) {
      for (double t3 = 0; t3 <= 90.0; t3 += 2.5) {
        const Eigen::Vector3d tip = TipMarkerInMpFrame(model, f, Flex(model, f, DegToRad(t2), DegToRad(t3)));
        const PlanarIkResult ik = ExactPlanarIk(model, f, tip.x(), tip.y());
        EXPECT_FALSE(ik.clamped) << FingerName(f) << " " << t2 << " " << t3;
        // Near a straight finger (t3 -> 0) r(t3) is flat: |d theta3| ~ sqrt(eps).
        const double tol3 = t3 == 0.0 ? 1e-6 : kExactTolRad;
        ASSERT_NEAR(ik.theta2_rad, DegToRad(t2), t3 == 0.0 ? 1e-6 : kExactTolRad) << FingerName(f) << " " << t2 << " " << t3;
        ASSERT_NEAR(ik.theta3_rad, DegToRad(t3), tol3) << FingerName(f) << " " << t2 << " " << t3;
      }
    }
  }
}

TEST(ExactPlanarIk, TinyAndLimitAngles) {
  const HandModel model;
  for (double t3 : {1e-8, 1e-4, DegToRad(90) - 1e-9}) {
    const Eigen::Vector3d tip = TipMarkerInMpFrame(model, Finger::kIndex, Flex(model, Finger::kIndex, 0.3, t3));
    const PlanarIkResult ik = ExactPlanarIk(model, Finger::kIndex, tip.x(), tip.y());
    const Eigen::Vector3d back = TipMarkerInMpFrame(model, Finger::kIndex, Flex(model, Finger::kIndex, ik.theta2_rad, ik.theta3_rad));
    EXPECT_LT((back - tip).norm(), 1e-9) << t3;
  }
}

TEST(ExactPlanarIk, UnreachableTargetsAreClampedAndReported) {
  const HandModel model;
  const PlanarIkResult far = ExactPlanarIk(model, Finger::kMiddle, 500.0, 0.0);
  EXPECT_TRUE(far.clamped);
  EXPECT_NEAR(far.theta3_rad, 0.0, 1e-12);
  const PlanarIkResult near = ExactPlanarIk(model, Finger::kMiddle, 1.0, 1.0);
  EXPECT_TRUE(near.clamped);
  EXPECT_NEAR(near.theta3_rad, DegToRad(90), 1e-12);
  const PlanarIkResult backwards = ExactPlanarIk(model, Finger::kMiddle, 50.0, -50.0);  // hyperextended
  EXPECT_TRUE(backwards.clamped);
  EXPECT_TRUE(std::isfinite(backwards.theta2_rad) && std::isfinite(backwards.theta3_rad));
}

TEST(SolutionFunctions, SolveClampsOutsideTheReachableRegion) {
  const HandModel model;
  const SolutionFunctions sf = SolutionFunctions::Fit(model);
  EXPECT_TRUE(sf.Solve(Finger::kRing, 1000.0, 10.0).clamped);
  EXPECT_TRUE(sf.Solve(Finger::kRing, 60.0, -80.0).clamped);
  const PlanarIkResult nan = sf.Solve(Finger::kRing, std::nan(""), std::nan(""));
  EXPECT_TRUE(nan.clamped);
  EXPECT_TRUE(std::isfinite(nan.theta2_rad) && std::isfinite(nan.theta3_rad));
  const Eigen::Vector3d tip = TipMarkerInMpFrame(model, Finger::kRing, Flex(model, Finger::kRing, DegToRad(40), DegToRad(40)));
  const REta re = REtaFromTip(tip.x(), tip.y());
  EXPECT_FALSE(sf.Solve(Finger::kRing, re.r_mm, re.eta_deg).clamped);
}

TEST(SolutionFunctions, JsonRoundTrip) {
  const SolutionFunctions sf = SolutionFunctions::Fit(HandModel());
  const SolutionFunctions back = SolutionFunctions::FromJson(Json::parse(sf.ToJson().dump()), "round trip");
  EXPECT_EQ(back.ToJson().dump(), sf.ToJson().dump());
  Json broken = sf.ToJson();
  broken["fingers"]["ring"].erase("eq8_r_quadratic_ABC");
  EXPECT_THROW(SolutionFunctions::FromJson(broken, "broken"), std::invalid_argument);
  EXPECT_THROW(SolutionFunctions::Fit(HandModel(), 0.0), std::invalid_argument);
}

// The shipped coefficients (generated by `handfit solution-functions --out
// assets/solution_functions.json`) are what regenerating gives.
TEST(SolutionFunctions, ShippedAssetMatchesRegeneration) {
  const Json shipped = ReadJsonFile(std::string(HANDFIT_ASSETS_DIR) + "/solution_functions.json");
  const SolutionFunctions from_file = SolutionFunctions::FromJson(shipped, "assets/solution_functions.json");
  const SolutionFunctions fresh = SolutionFunctions::Fit(HandModel());
  for (Finger f : kAllFingers) {
    const FingerSolutionFunction& a = from_file.finger(f);
    const FingerSolutionFunction& b = fresh.finger(f);
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(a.r_coeffs[i], b.r_coeffs[i], 1e-9 * (1 + std::abs(b.r_coeffs[i]))) << FingerName(f);
      EXPECT_NEAR(a.eta_coeffs[i], b.eta_coeffs[i], 1e-9 * (1 + std::abs(b.eta_coeffs[i]))) << FingerName(f);
    }
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(a.r_quadratic[i], b.r_quadratic[i], 1e-9 * (1 + std::abs(b.r_quadratic[i]))) << FingerName(f);
      EXPECT_NEAR(a.eta_lower[i], b.eta_lower[i], 1e-9 * (1 + std::abs(b.eta_lower[i]))) << FingerName(f);
      EXPECT_NEAR(a.eta_upper[i], b.eta_upper[i], 1e-9 * (1 + std::abs(b.eta_upper[i]))) << FingerName(f);
    }
  }
}

}  // namespace
}  // namespace handfit
