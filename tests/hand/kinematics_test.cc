#include "hand/kinematics.h"

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/units.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

constexpr double kTolMm = 1e-9;

// An independent D-H matrix, written from the paper's A matrix (§3.2.2.5) element by element.
Eigen::Matrix4d PaperA(double theta, double alpha, double a, double d) {
  Eigen::Matrix4d m;
  m << std::cos(theta), -std::cos(alpha) * std::sin(theta), std::sin(alpha) * std::sin(theta), a * std::cos(theta),
      std::sin(theta), std::cos(alpha) * std::cos(theta), -std::sin(alpha) * std::cos(theta), a * std::sin(theta), 0,
      std::sin(alpha), std::cos(alpha), d, 0, 0, 0, 1;
  return m;
}

// Eq. (11): W = Trans * Rx * Ry * Rz, from explicit matrices.
Eigen::Matrix4d PaperW(const HandPose& pose) {
  auto rx = [](double p) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.block<2, 2>(1, 1) << std::cos(p), -std::sin(p), std::sin(p), std::cos(p);
    return m;
  };
  auto ry = [](double p) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m(0, 0) = std::cos(p), m(0, 2) = std::sin(p), m(2, 0) = -std::sin(p), m(2, 2) = std::cos(p);
    return m;
  };
  auto rz = [](double p) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.block<2, 2>(0, 0) << std::cos(p), -std::sin(p), std::sin(p), std::cos(p);
    return m;
  };
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.block<3, 1>(0, 3) << pose[kWristTx], pose[kWristTy], pose[kWristTz];
  return t * rx(pose[kWristRx]) * ry(pose[kWristRy]) * rz(pose[kWristRz]);
}

HandPose RandomFullPose(const HandModel& model, Rng& rng) {
  HandPose pose;
  for (int d = 0; d < kNumDofs; ++d) {
    const JointLimit& lim = model.limit(d);
    pose[d] = IsTranslationDof(d) ? UniformReal(rng, -300, 300) : UniformReal(rng, lim.lower, lim.upper);
  }
  return pose;
}

TEST(ForwardKinematics, MatchesIndependentProductOfDhMatrices) {
  const HandModel model;
  Rng rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const HandPose pose = RandomFullPose(model, rng);
    const HandKinematics kin = ForwardKinematics(model, pose);
    for (Finger f : kAllFingers) {
      Eigen::Matrix4d world_from_frame = PaperW(pose) * model.WristFromBase(f).matrix();
      for (int k = 0; k < kRowsPerFinger; ++k) {
        const DhRow& row = model.Rows(f)[k];
        const double theta = row.theta_offset_rad + (row.dof >= 0 ? pose[row.dof] : 0.0);
        world_from_frame = world_from_frame * PaperA(theta, row.alpha_rad, row.a_mm, row.d_mm);
        ASSERT_THAT(kin.WorldFromFrame(f, k + 1).matrix(), EigenNear(world_from_frame, kTolMm))
            << FingerName(f) << " frame " << k + 1 << " trial " << trial;
      }
    }
  }
}

TEST(ForwardKinematics, FramesAreInTopologicalOrder) {
  const HandModel model;
  EXPECT_EQ(model.Parent(0), -1);
  for (int i = 1; i < kNumFrames; ++i) EXPECT_LT(model.Parent(i), i);
}

TEST(ForwardKinematics, StraightFingersHaveThePapersMpToTipLengths) {
  const HandModel model;
  const HandKinematics kin = ForwardKinematics(model, HandPose());
  const std::array<double, kNumFingers> expected = {60.0, 88.0, 103.9, 93.0, 77.0};
  const std::array<int, kNumFingers> mcp_keypoint = {2, 5, 9, 13, 17};
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    EXPECT_NEAR((kin.keypoints[TipKeypoint(f)] - kin.keypoints[mcp_keypoint[i]]).norm(), expected[i], kTolMm)
        << FingerName(f);
    EXPECT_NEAR(model.FingerLengthMm(f), expected[i], kTolMm);
  }
}

TEST(ForwardKinematics, HandScaleScalesEveryLength) {
  HandScale scale;
  scale.uniform = 1.2;
  scale.finger[FingerIndex(Finger::kRing)] = 0.9;
  const HandModel big(scale);
  const HandModel base;
  EXPECT_NEAR(big.FingerLengthMm(Finger::kIndex), 1.2 * 88.0, kTolMm);
  EXPECT_NEAR(big.FingerLengthMm(Finger::kRing), 1.2 * 0.9 * 93.0, kTolMm);
  const HandKinematics a = ForwardKinematics(base, HandPose());
  const HandKinematics b = ForwardKinematics(big, HandPose());
  EXPECT_THAT(b.markers[kPalmMarker], EigenNear(1.2 * a.markers[kPalmMarker], kTolMm));
}

TEST(ForwardKinematics, FlexionBendsTowardsThePalmAndAbductionTowardsTheThumb) {
  const HandModel model;
  const HandKinematics straight = ForwardKinematics(model, HandPose());
  HandPose bent;
  bent[kIndexMcpFlex] = DegToRad(60);
  const HandKinematics flexed = ForwardKinematics(model, bent);
  // Volar is +y in the wrist frame (= world here): the tip moves to +y.
  EXPECT_GT(flexed.keypoints[TipKeypoint(Finger::kIndex)].y(), straight.keypoints[TipKeypoint(Finger::kIndex)].y() + 30);
  HandPose spread;
  spread[kIndexMcpAbd] = DegToRad(15);
  const HandKinematics abducted = ForwardKinematics(model, spread);
  // Radial (towards the thumb) is +z for a right hand.
  EXPECT_GT(abducted.keypoints[TipKeypoint(Finger::kIndex)].z(), straight.keypoints[TipKeypoint(Finger::kIndex)].z() + 10);
}

// The flexion angles of f's planar chain after its MP frame, as TipInMpFrame takes them: the
// thumb's MCP and IP flexions (no third joint), or a finger's MP, PIP and DIP flexions.
std::array<double, 3> PlanarFlexAngles(const HandPose& pose, Finger f) {
  const int d = FirstDof(f);
  return f == Finger::kThumb ? std::array<double, 3>{pose[d + 3], pose[d + 4], 0.0}
                             : std::array<double, 3>{pose[d + 1], pose[d + 2], pose[d + 3]};
}

TEST(TipInMpFrame, AgreesWithFullKinematics) {
  const HandModel model;
  Rng rng(11);
  for (int trial = 0; trial < 100; ++trial) {
    const HandPose pose = RandomFullPose(model, rng);
    const HandKinematics kin = ForwardKinematics(model, pose);
    for (Finger f : kAllFingers) {
      const std::array<double, 3> flex = PlanarFlexAngles(pose, f);
      const Eigen::Vector3d tip_in_mp =
          kin.WorldFromFrame(f, MpFrame(f)).inverse() * kin.keypoints[TipKeypoint(f)];
      ASSERT_THAT(tip_in_mp, EigenNear(TipInMpFrame(model, f, flex), 1e-9)) << FingerName(f);
    }
  }
}

TEST(MarkerSites, TipMarkersSitOnTheFingertipAndSurfaceMarkersFollowTheWrist) {
  const HandModel model;
  ASSERT_NEAR(model.TipMarkerOffsetMm(), 5.0, 0.0);  // the default marker radius
  Rng rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const HandPose pose = RandomFullPose(model, rng);
    const HandKinematics kin = ForwardKinematics(model, pose);
    for (Finger f : kAllFingers) {
      // Tip keypoint + offset along the distal phalanx (from the last joint keypoint to the tip).
      const Eigen::Vector3d tip = kin.keypoints[TipKeypoint(f)];
      const Eigen::Vector3d distal = (tip - kin.keypoints[TipKeypoint(f) - 1]).normalized();
      EXPECT_THAT(kin.markers[kThumbTip + FingerIndex(f)], EigenNear(tip + 5.0 * distal, kTolMm)) << FingerName(f);
    }
    EXPECT_THAT(kin.markers[kWristMarker], EigenNear(pose.WorldFromWrist() * model.WristMarkerInWrist(), kTolMm));
    EXPECT_THAT(kin.markers[kPalmMarker], EigenNear(pose.WorldFromWrist() * model.PalmMarkerInWrist(), kTolMm));
  }
}

TEST(MarkerSites, ZeroOffsetPutsTheTipMarkersOnTheTipKeypoints) {
  HandShape dims = HandShape::Default();
  dims.tip_marker_offset_mm = 0.0;
  const HandModel model(dims);
  Rng rng(4);
  const HandKinematics kin = ForwardKinematics(model, RandomFullPose(model, rng));
  for (Finger f : kAllFingers) {
    EXPECT_THAT(kin.markers[kThumbTip + FingerIndex(f)], EigenNear(kin.keypoints[TipKeypoint(f)], kTolMm));
  }
  dims.tip_marker_offset_mm = -1.0;
  EXPECT_THROW(HandModel{dims}, std::invalid_argument);
  dims.tip_marker_offset_mm = std::nan("");
  EXPECT_THROW(HandModel{dims}, std::invalid_argument);
}

// The offset scales with HandScale::uniform (so a uniformly scaled hand is exactly the unit
// hand times s, which the fitter's hand-scale trick relies on) but not with a finger factor.
TEST(MarkerSites, OffsetScalesWithTheUniformHandScaleOnly) {
  HandScale scale;
  scale.uniform = 1.2;
  const HandModel big(scale);
  const HandModel base;
  EXPECT_NEAR(big.TipMarkerOffsetMm(), 6.0, kTolMm);
  Rng rng(5);
  HandPose pose = RandomFullPose(base, rng);
  const HandKinematics a = ForwardKinematics(base, pose);
  for (int d = kWristTx; d <= kWristTz; ++d) pose[d] *= 1.2;
  const HandKinematics b = ForwardKinematics(big, pose);
  for (int m = 0; m < kNumMarkers; ++m) EXPECT_THAT(b.markers[m], EigenNear(1.2 * a.markers[m], 1e-9)) << m;
  scale.uniform = 1.0;
  scale.finger[FingerIndex(Finger::kRing)] = 0.8;
  EXPECT_NEAR(HandModel(scale).TipMarkerOffsetMm(), 5.0, kTolMm);
}

TEST(TipMarkerInMpFrame, AgreesWithFullKinematicsMarkers) {
  const HandModel model;
  Rng rng(12);
  for (int trial = 0; trial < 100; ++trial) {
    const HandPose pose = RandomFullPose(model, rng);
    const HandKinematics kin = ForwardKinematics(model, pose);
    for (Finger f : kAllFingers) {
      const std::array<double, 3> flex = PlanarFlexAngles(pose, f);
      const Eigen::Vector3d marker_in_mp =
          kin.WorldFromFrame(f, MpFrame(f)).inverse() * kin.markers[kThumbTip + FingerIndex(f)];
      ASSERT_THAT(marker_in_mp, EigenNear(TipMarkerInMpFrame(model, f, flex), 1e-9)) << FingerName(f);
    }
  }
}

}  // namespace
}  // namespace handfit
