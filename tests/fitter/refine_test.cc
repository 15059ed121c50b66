#include "fitter/refine.h"

#include <gtest/gtest.h>

#include "core/units.h"
#include "tests/fitter/fit_test_util.h"

namespace handfit {
namespace {

constexpr double kStepRad = 1e-6;
constexpr double kJacobianTol = 1e-5;  // mm per rad (or per mm), central differences

std::array<Eigen::Vector3d, kNumMarkers> Sites(const HandModel& model, const ReducedPose& p) {
  std::array<Eigen::Vector3d, kNumMarkers> s;
  MarkerSitesAndJacobian(model, p, RotationParam::kEuler, &s, nullptr);
  return s;
}

TEST(MarkerSitesAndJacobian, EulerColumnsMatchFiniteDifferences) {
  const HandModel model;
  for (int trial = 0; trial < 20; ++trial) {
    Rng rng = RngForItem(5, static_cast<uint64_t>(trial));
    const ReducedPose p = ToReduced(model, testing::RandomPose(model, rng));
    std::array<Eigen::Vector3d, kNumMarkers> sites;
    MarkerJacobianMatrix j;
    MarkerSitesAndJacobian(model, p, RotationParam::kEuler, &sites, &j);
    for (int k = 0; k < kNumReduced; ++k) {
      ReducedPose plus = p, minus = p;
      plus[k] += kStepRad;
      minus[k] -= kStepRad;
      const auto sp = Sites(model, plus), sm = Sites(model, minus);
      for (int m = 0; m < kNumMarkers; ++m) {
        const Eigen::Vector3d fd = (sp[m] - sm[m]) / (2 * kStepRad);
        ASSERT_LT((fd - j.block<3, 1>(3 * m, k)).norm(), kJacobianTol * (1 + fd.norm()))
            << "trial " << trial << " param " << k << " marker " << m;
      }
    }
  }
}

TEST(MarkerSitesAndJacobian, LocalRotationColumnsMatchFiniteDifferences) {
  const HandModel model;
  Rng rng(9);
  const ReducedPose p = ToReduced(model, testing::RandomPose(model, rng));
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  MarkerJacobianMatrix j;
  MarkerSitesAndJacobian(model, p, RotationParam::kLocal, &sites, &j);
  const Eigen::Matrix3d r = RotationFromEulerXyz({p[kRWristRx], p[kRWristRy], p[kRWristRz]});
  for (int k = 0; k < 3; ++k) {
    auto perturbed = [&](double h) {
      const Eigen::Matrix3d rk = r * Eigen::AngleAxisd(h, Eigen::Vector3d::Unit(k)).toRotationMatrix();
      ReducedPose q = p;
      const Eigen::Vector3d phi = EulerXyzFromRotation(rk);
      q[kRWristRx] = phi.x();
      q[kRWristRy] = phi.y();
      q[kRWristRz] = phi.z();
      return Sites(model, q);
    };
    const auto sp = perturbed(kStepRad), sm = perturbed(-kStepRad);
    for (int m = 0; m < kNumMarkers; ++m) {
      const Eigen::Vector3d fd = (sp[m] - sm[m]) / (2 * kStepRad);
      EXPECT_LT((fd - j.block<3, 1>(3 * m, kRWristRx + k)).norm(), kJacobianTol * (1 + fd.norm())) << k << " " << m;
    }
  }
}

TEST(RefineLeastSquares, ConvergesFromAPerturbedStart) {
  const HandModel model;
  Rng rng(11);
  const HandPose truth = testing::RandomPose(model, rng);
  const HandKinematics kin = ForwardKinematics(model, truth);
  std::array<bool, kNumMarkers> present;
  present.fill(true);
  ReducedPose start = ToReduced(model, truth);
  for (int i = kRWristRx; i < kNumReduced; ++i) start[i] += DegToRad(3);
  const auto limits = ReducedLimits(model);
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) start[i] = std::clamp(start[i], limits[i].lower, limits[i].upper);
  const LeastSquaresFit fit = RefineLeastSquares(model, kin.markers, present, start, 100);
  EXPECT_TRUE(fit.converged);
  EXPECT_LT(fit.final_cost, 1e-8);
}


// The oracle fits of the noise section: half of the parameters given, the other half fitted.
class RefineWithFrozenParameters : public ::testing::Test {
 protected:
  void SetUp() override {
    Rng rng(23);
    truth = testing::RandomPose(model, rng);
    markers = ForwardKinematics(model, truth).markers;
    present.fill(true);
    const auto limits = ReducedLimits(model);
    start = ToReduced(model, truth);
    for (int i = kRWristTx; i <= kRWristTz; ++i) start[i] += 4.0;
    for (int i = kRWristRx; i < kNumReduced; ++i) start[i] += DegToRad(4);
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) start[i] = std::clamp(start[i], limits[i].lower, limits[i].upper);
  }
  // Freezes the wrist (i < 6) or the fingers (i >= 6) at the truth; the rest starts perturbed.
  ReducedMask Freeze(bool wrist) {
    ReducedMask frozen{};
    const ReducedPose exact = ToReduced(model, truth);
    for (int i = 0; i < kNumReduced; ++i) {
      frozen[static_cast<size_t>(i)] = (i < kRThumbCmcRot) == wrist;
      if (frozen[static_cast<size_t>(i)]) start[i] = exact[i];
    }
    return frozen;
  }
  const HandModel model;
  HandPose truth;
  std::array<Eigen::Vector3d, kNumMarkers> markers;
  std::array<bool, kNumMarkers> present;
  ReducedPose start;
};

TEST_F(RefineWithFrozenParameters, FingersGivenTheWristIsRecoveredAndTheFingersDoNotMove) {
  const ReducedMask frozen = Freeze(/*wrist=*/false);
  const LeastSquaresFit fit = RefineLeastSquares(model, markers, present, start, 100, RefineTerms{frozen});
  const ReducedPose exact = ToReduced(model, truth);
  EXPECT_LT(fit.final_cost, 1e-8);
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) EXPECT_EQ(fit.pose[i], start[i]) << i;
  for (int i = kRWristTx; i <= kRWristTz; ++i) EXPECT_NEAR(fit.pose[i], exact[i], 1e-5) << i;
  for (int i = kRWristRx; i <= kRWristRz; ++i) EXPECT_NEAR(fit.pose[i], exact[i], 1e-7) << i;
}

TEST_F(RefineWithFrozenParameters, WristGivenTheFingersAreRecoveredAndTheWristDoesNotMove) {
  const ReducedMask frozen = Freeze(/*wrist=*/true);
  const LeastSquaresFit fit = RefineLeastSquares(model, markers, present, start, 100, RefineTerms{frozen});
  const ReducedPose exact = ToReduced(model, truth);
  EXPECT_LT(fit.final_cost, 1e-8);
  // The rotation goes through a matrix and back to Euler angles at every step: round-off only.
  for (int i = kRWristTx; i < kRThumbCmcRot; ++i) EXPECT_NEAR(fit.pose[i], start[i], 1e-12) << i;
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) EXPECT_NEAR(fit.pose[i], exact[i], 1e-6) << i;
}

TEST_F(RefineWithFrozenParameters, NothingFrozenIsTheUnmaskedSolve) {
  const LeastSquaresFit a = RefineLeastSquares(model, markers, present, start, 100);
  const LeastSquaresFit b = RefineLeastSquares(model, markers, present, start, 100, RefineTerms{});
  EXPECT_EQ(a.pose.p, b.pose.p);
  EXPECT_EQ(a.iterations, b.iterations);
}

}  // namespace
}  // namespace handfit
