#include "dataset/scene_sampler.h"

#include <gtest/gtest.h>

#include "core/camera.h"
#include "hand/kinematics.h"

namespace handfit::dataset {
namespace {

DatasetConfig TestConfig() { return LoadDatasetConfig(DefaultConfigPath()); }

TEST(SampleScene, SameSeedAndIndexGiveTheSameDraws) {
  const DatasetConfig config = TestConfig();
  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  for (uint64_t i : {0ull, 5ull, 123456789ull}) {
    const SampledScene a = SampleScene(config, gestures, 0, i);
    const SampledScene b = SampleScene(config, gestures, 0, i);
    EXPECT_EQ(SampledSceneToJson(a).dump(), SampledSceneToJson(b).dump());
    EXPECT_EQ(a.pose.q, b.pose.q);
    EXPECT_TRUE(a.cam1_from_world.isApprox(b.cam1_from_world, 0.0));
  }
}

TEST(SampleScene, IndicesAndSeedsGiveDifferentDraws) {
  DatasetConfig config = TestConfig();
  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  const SampledScene a = SampleScene(config, gestures, 0, 3);
  const SampledScene b = SampleScene(config, gestures, 0, 4);
  EXPECT_NE(a.pose.q, b.pose.q);
  config.seed = 2;
  const SampledScene c = SampleScene(config, gestures, 0, 3);
  EXPECT_NE(a.pose.q, c.pose.q);
}

TEST(SampleScene, ChangingOneSectionLeavesTheOthersUnchanged) {
  DatasetConfig config = TestConfig();
  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  const SampledScene a = SampleScene(config, gestures, 0, 11);
  config.lights.count = {4, 4};
  config.background.noise_weight = 0.0;
  const SampledScene b = SampleScene(config, gestures, 0, 11);
  EXPECT_EQ(a.pose.q, b.pose.q);
  EXPECT_EQ(a.skin_srgb, b.skin_srgb);
  EXPECT_EQ(b.lighting.lights.size(), 4u);
}

TEST(SampleScene, DrawsStayWithinTheConfiguredRanges) {
  const DatasetConfig config = TestConfig();
  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  constexpr double kSlackRad = 1e-9;
  int gestures_seen = 0;
  for (uint64_t i = 0; i < 200; ++i) {
    const SampledScene s = SampleScene(config, gestures, 0, i);
    ASSERT_NO_THROW(s.scale.Check());
    ASSERT_GE(s.scale.uniform, config.hand_scale.uniform.lo);
    ASSERT_LE(s.scale.uniform, config.hand_scale.uniform.hi);
    const HandModel model(s.scale);
    ASSERT_TRUE(IsWithinLimits(model, s.pose, kSlackRad)) << "sample " << i;
    ASSERT_LT(ConstraintViolationRad(model, s.pose), 1e-9) << "sample " << i;
    ASSERT_NO_THROW(s.calibration.Check());
    ASSERT_GE(s.rig.baseline_mm, config.rig.baseline_mm.lo);
    ASSERT_LE(s.rig.baseline_mm, config.rig.baseline_mm.hi);
    ASSERT_NEAR(s.calibration.BaselineMm(), s.rig.baseline_mm, 1e-6);
    ASSERT_GE(s.lighting.lights.size(), 1u);
    ASSERT_LE(s.lighting.lights.size(), 3u);
    gestures_seen += s.pose_source.rfind("gesture:", 0) == 0;
    // The palm marker is in front of camera 1 and projects inside its image.
    const HandKinematics kin = ForwardKinematics(model, s.pose);
    const auto px = ProjectToPixel(s.calibration.camera1, s.cam1_from_world * kin.markers[kPalmMarker]);
    ASSERT_TRUE(px.has_value());
    ASSERT_GT(px->x(), 0);
    ASSERT_LT(px->x(), s.calibration.camera1.width_px);
    // Camera 2 from the calibration agrees with the sampled camera-2 pose.
    const Eigen::Vector3d p1 = s.cam1_from_world * kin.markers[kPalmMarker];
    ASSERT_LT(((s.calibration.R * p1 + s.calibration.T) - s.cam2_from_world * kin.markers[kPalmMarker]).norm(), 1e-9);
  }
  // The default config mixes uniform poses and gestures about 1:1.
  EXPECT_GT(gestures_seen, 60);
  EXPECT_LT(gestures_seen, 140);
}

TEST(SampleScene, UniformOnlyConfigNeverPicksAGesture) {
  DatasetConfig config = TestConfig();
  config.pose.gesture_weight = 0.0;
  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  for (uint64_t i = 0; i < 50; ++i) EXPECT_EQ(SampleScene(config, gestures, 0, i).pose_source, "uniform");
}

}  // namespace
}  // namespace handfit::dataset
