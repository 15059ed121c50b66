#include "hand/hand_pose.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/units.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

constexpr double kTolRad = 1e-12;

TEST(ReducedPose, RoundTripsThroughTheFullVector) {
  const HandModel model;
  Rng rng(5);
  const auto limits = ReducedLimits(model);
  for (int trial = 0; trial < 500; ++trial) {
    ReducedPose reduced;
    for (int i = 0; i < kNumReduced; ++i) {
      reduced[i] = i < 3 ? UniformReal(rng, -500, 500) : UniformReal(rng, limits[i].lower, limits[i].upper);
    }
    const HandPose full = ToFull(model, reduced);
    EXPECT_LT(ConstraintViolationRad(model, full), kTolRad);
    const ReducedPose back = ToReduced(model, full);
    for (int i = 0; i < kNumReduced; ++i) ASSERT_NEAR(back[i], reduced[i], kTolRad) << i;
    ASSERT_TRUE(IsWithinLimits(model, full)) << "trial " << trial;
  }
}

TEST(ReducedPose, AppliesThePapersConstraints) {
  const HandModel model;
  ReducedPose reduced;
  reduced[kRThumbCmcRot] = DegToRad(30);
  reduced[kRIndexPip] = DegToRad(60);
  const HandPose full = ToFull(model, reduced);
  EXPECT_NEAR(RadToDeg(full[kIndexDip]), 40.0, 1e-9);                  // theta4 = 2/3 theta3
  EXPECT_NEAR(RadToDeg(full[kThumbCmcFlex]), -0.643 * 30 + 45, 1e-9);  // Eq. (18)
  EXPECT_NEAR(RadToDeg(full[kThumbMcpAbd]), 30 / 7.5, 1e-9);
  EXPECT_EQ(full[kMiddleMcpAbd], 0.0);
}

TEST(ToReduced, RejectsAPoseThatViolatesAConstraint) {
  const HandModel model;
  HandPose pose = ToFull(model, ReducedPose());
  pose[kRingDip] = DegToRad(10);
  try {
    ToReduced(model, pose);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("ring_dip"));
  }
}

TEST(CheckWithinLimits, NamesTheJointAndTheRange) {
  const HandModel model;
  HandPose pose;
  pose[kIndexPip] = DegToRad(95);
  try {
    CheckWithinLimits(model, pose);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("index_pip angle 95"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("[0, 90]"));
  }
  pose[kIndexPip] = std::nan("");
  EXPECT_THROW(CheckWithinLimits(model, pose), std::invalid_argument);
}

TEST(EulerXyz, RoundTripsAwayFromGimbalLock) {
  Rng rng(9);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d phi(UniformReal(rng, -3.1, 3.1), UniformReal(rng, -1.5, 1.5), UniformReal(rng, -3.1, 3.1));
    ASSERT_THAT(EulerXyzFromRotation(RotationFromEulerXyz(phi)), EigenNear(phi, 1e-9));
  }
}

TEST(EulerXyz, GimbalLockStillReproducesTheRotation) {
  const Eigen::Vector3d phi(0.3, kPi / 2, 0.2);
  const Eigen::Matrix3d r = RotationFromEulerXyz(phi);
  EXPECT_THAT(RotationFromEulerXyz(EulerXyzFromRotation(r)), EigenNear(r, 1e-9));
}

TEST(SampleFingerPose, IsDeterministicAndWithinLimits) {
  const HandModel model;
  Rng a(42), b(42);
  for (int i = 0; i < 100; ++i) {
    const HandPose pa = SampleFingerPose(model, a);
    const HandPose pb = SampleFingerPose(model, b);
    ASSERT_EQ(pa.q, pb.q);
    ASSERT_TRUE(IsWithinLimits(model, pa));
  }
}

}  // namespace
}  // namespace handfit
