#include "hand/webxr_hand.h"

#include <cmath>
#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/rng.h"
#include "core/units.h"
#include "hand/pose_io.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

constexpr double kJointTolMm = 1e-6;    // driven joints land on our keypoints
constexpr double kSiteTolMm = 0.5;      // marker sphere centres
constexpr double kUnitNormalTol = 1e-4;
constexpr double kBoxSlackMm = 10.0;    // keypoints vs the WebXR skin's bounding box
constexpr double kTipVertexTolMm = 3.0; // tip marker site to the nearest WebXR skin vertex

#define SKIP_WITHOUT_ASSET()                                                                             \
  if (!std::filesystem::exists(DefaultWebXrHandPath())) {                                               \
    GTEST_SKIP() << "WebXR hand not found at " << DefaultWebXrHandPath() << " (run assets/fetch-webxr-hand.sh)"; \
  }

const WebXrHand& Hand() {
  static const WebXrHand hand = LoadWebXrHand(DefaultWebXrHandPath());
  return hand;
}

HandPose RandomPose(const HandModel& model, Rng& rng) {
  HandPose pose = SampleFingerPose(model, rng);
  const Eigen::Vector3d axis = Eigen::Vector3d(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng)).normalized();
  Eigen::Isometry3d world_from_wrist = Eigen::Isometry3d::Identity();
  world_from_wrist.linear() = Eigen::AngleAxisd(UniformReal(rng, -kPi, kPi), axis).toRotationMatrix();
  world_from_wrist.translation() = Eigen::Vector3d(UniformReal(rng, -100, 100), UniformReal(rng, -100, 100), 500);
  pose.SetWorldFromWrist(world_from_wrist);
  return pose;
}

TEST(LoadWebXrHand, MissingFileIsAClearError) {
  try {
    LoadWebXrHand("/nonexistent/right.glb");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("/nonexistent/right.glb"));
  }
}

TEST(LoadWebXrHand, ReadsTheSkinnedAsset) {
  SKIP_WITHOUT_ASSET();
  const WebXrHand& hand = Hand();
  EXPECT_EQ(hand.bind_positions.size(), 1360u);
  EXPECT_EQ(hand.triangles.size(), 2314u);
  ASSERT_EQ(hand.weights.size(), hand.bind_positions.size());
  for (const auto& w : hand.weights) EXPECT_NEAR(w[0] + w[1] + w[2] + w[3], 1.0f, 1e-5f);
  // The bind pose is a right hand about our size: wrist to middle MCP 80-110 mm.
  const double palm_mm = (hand.mesh_from_joint[11].translation() - hand.mesh_from_joint[0].translation()).norm();
  EXPECT_GT(palm_mm, 80.0);
  EXPECT_LT(palm_mm, 110.0);
}

TEST(WebXrSkinningMatrices, JointsFollowOurKeypoints) {
  SKIP_WITHOUT_ASSET();
  const HandModel model;
  Rng rng(11);
  for (int i = 0; i < 10; ++i) {
    const HandKinematics kin = ForwardKinematics(model, RandomPose(model, rng));
    const auto skin = WebXrSkinningMatrices(Hand(), model, kin);
    // Bind-pose point of joint j; for the tip joints, the fingertip surface end the distal bone aims at.
    const auto bind = [](int j) -> Eigen::Vector3d {
      return j % 5 == 4 ? Hand().fingertip_in_mesh[j / 5] : Eigen::Vector3d(Hand().mesh_from_joint[j].translation());
    };
    // WebXR joint -> our keypoint, for every joint that has one.
    const std::vector<std::pair<int, int>> pairs = {
        {0, 0},   {1, 1},   {2, 2},   {3, 3},   {4, 4},   {6, 5},   {7, 6},   {8, 7},   {9, 8},   {11, 9},  {12, 10},
        {13, 11}, {14, 12}, {16, 13}, {17, 14}, {18, 15}, {19, 16}, {21, 17}, {22, 18}, {23, 19}, {24, 20}};
    for (const auto& [j, k] : pairs) {
      EXPECT_THAT(Eigen::Vector3d(skin[j] * bind(j)), EigenNear(kin.keypoints[k], kJointTolMm))
          << WebXrJointNames()[j] << " vs " << KeypointNames()[k];
    }
    // The parent bone's matrix carries the child joint there too (bones are not torn apart).
    for (const auto& [j, k] : pairs) {
      if (j == 0 || j == 1) continue;  // the wrist and the thumb metacarpal have no parent bone aimed at them
      EXPECT_THAT(Eigen::Vector3d(skin[j - 1] * bind(j)), EigenNear(kin.keypoints[k], kJointTolMm))
          << WebXrJointNames()[j - 1] << " end";
    }
    for (const auto& m : skin) EXPECT_GT(m.linear().determinant(), 0.0);
  }
}

TEST(PoseWebXrHand, PosedMeshIsValid) {
  SKIP_WITHOUT_ASSET();
  const HandModel model;
  Rng rng(5);
  for (int i = 0; i < 8; ++i) {
    const HandPose pose = i == 0 ? LoadGesture(model, "fist") : RandomPose(model, rng);
    const HandKinematics kin = ForwardKinematics(model, pose);
    const Mesh mesh = PoseWebXrHand(Hand(), model, kin, DefaultPalette());
    ASSERT_EQ(mesh.normals.size(), mesh.NumVertices());
    ASSERT_EQ(mesh.labels.size(), mesh.NumVertices());
    ASSERT_EQ(mesh.colors.size(), mesh.NumVertices());
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
    std::array<Eigen::Vector3d, kNumMarkers> sum;
    std::array<int, kNumMarkers> count{};
    for (auto& s : sum) s.setZero();
    for (size_t v = 0; v < mesh.NumVertices(); ++v) {
      ASSERT_TRUE(mesh.positions[v].allFinite());
      ASSERT_NEAR(mesh.normals[v].norm(), 1.0, kUnitNormalTol);
      if (mesh.labels[v] == kLabelHand) {
        lo = lo.cwiseMin(mesh.positions[v].cast<double>());
        hi = hi.cwiseMax(mesh.positions[v].cast<double>());
      } else {
        const int m = mesh.labels[v] - kLabelFirstMarker;
        ASSERT_GE(m, 0);
        ASSERT_LT(m, kNumMarkers);
        sum[m] += mesh.positions[v].cast<double>();
        ++count[m];
      }
    }
    for (int m = 0; m < kNumMarkers; ++m) {
      ASSERT_GT(count[m], 0);
      EXPECT_LE((sum[m] / count[m] - kin.markers[m]).norm(), kSiteTolMm);
    }
    // Tip marker balls sit on the fingertips: the tip keypoint (the ball's contact point; its
    // centre is HandModel::TipMarkerOffsetMm() further out) is on the fingertip surface
    // (nearest skin vertex; the asset is coarse).
    for (int m = kThumbTip; m <= kLittleTip; ++m) {
      const Eigen::Vector3d contact = kin.keypoints[TipKeypoint(static_cast<Finger>(m - kThumbTip))];
      double nearest_mm = 1e30;
      for (size_t v = 0; v < mesh.NumVertices(); ++v) {
        if (mesh.labels[v] == kLabelHand) nearest_mm = std::min(nearest_mm, (mesh.positions[v].cast<double>() - contact).norm());
      }
      EXPECT_LE(nearest_mm, kTipVertexTolMm) << "marker " << m;
    }
    for (int k = 0; k < kNumKeypoints; ++k) {
      EXPECT_TRUE((kin.keypoints[k].array() >= lo.array() - kBoxSlackMm).all() &&
                  (kin.keypoints[k].array() <= hi.array() + kBoxSlackMm).all())
          << KeypointNames()[k];
    }
  }
}

TEST(PoseWebXrHand, Deterministic) {
  SKIP_WITHOUT_ASSET();
  const HandModel model;
  const HandKinematics kin = ForwardKinematics(model, LoadGesture(model, "ok"));
  const Mesh a = PoseWebXrHand(Hand(), model, kin, DefaultPalette());
  const Mesh b = PoseWebXrHand(LoadWebXrHand(DefaultWebXrHandPath()), model, kin, DefaultPalette());
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.triangles, b.triangles);
}

}  // namespace
}  // namespace handfit
