#include "dataset/scene_sampler.h"

#include <map>
#include <string>
#include <tuple>
#include <vector>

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

// hand_shape "anthropometric" and a handedness mix: each sample takes one of the pool's sampled hands
// (the same hand for the same pool index, whatever the sample), about left_fraction of them left;
// the other sections' draws, the pose included, do not change.
TEST(SampleScene, HandShapePoolAndHandednessMix) {
  DatasetConfig config = TestConfig();
  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  const SampledScene plain = SampleScene(config, gestures, 0, 17);
  EXPECT_EQ(plain.hand_shape_index, -1);
  EXPECT_TRUE(plain.hand_shape == HandShape::Default());
  config.hand_shape.sampler = "anthropometric";
  config.hand_shape.pool = 8;
  config.handedness.left_fraction = 0.5;
  int left = 0;
  std::map<int, HandShape> seen;
  constexpr int kSamples = 400;
  for (uint64_t i = 0; i < kSamples; ++i) {
    const SampledScene s = SampleScene(config, gestures, 0, i);
    ASSERT_GE(s.hand_shape_index, 0);
    ASSERT_LT(s.hand_shape_index, 8);
    const auto [it, fresh] = seen.emplace(s.hand_shape_index, s.hand_shape);
    if (!fresh) {
      ASSERT_TRUE(it->second == s.hand_shape) << "pool hand " << s.hand_shape_index;
    }
    ASSERT_TRUE(s.hand_shape == PooledHandShape(config, s.hand_shape_index));
    left += s.hand_side == Side::kLeft;
    ASSERT_TRUE(IsWithinLimits(SampledHandModel(s), s.pose, 1e-9));
  }
  EXPECT_EQ(seen.size(), 8u);
  EXPECT_NEAR(static_cast<double>(left) / kSamples, 0.5, 0.08);
  const SampledScene changed = SampleScene(config, gestures, 0, 17);
  EXPECT_EQ(changed.pose.q, plain.pose.q);
  EXPECT_EQ(changed.skin_srgb, plain.skin_srgb);
  EXPECT_FALSE(seen.at(0) == HandShape::Default());
}

TEST(DatasetConfigFromJson, HandShapeAndHandednessSections) {
  const Json json = {{"format", "handfit.dataset-config/1"},
                     {"hand_shape", {{"sampler", "anthropometric"}, {"pool", 16}, {"female_fraction", 0.3}}},
                     {"handedness", {{"left_fraction", 0.25}}}};
  const DatasetConfig c = DatasetConfigFromJson(json, "cfg");
  EXPECT_EQ(c.hand_shape.sampler, "anthropometric");
  EXPECT_EQ(c.hand_shape.pool, 16);
  EXPECT_EQ(c.handedness.left_fraction, 0.25);
  EXPECT_EQ(ConfigHash(DatasetConfigFromJson(ConfigToJson(c), "again")), ConfigHash(c));
  for (const auto& [key, value, message] : std::vector<std::tuple<std::string, Json, std::string>>{
           {"hand_shape", {{"sampler", "mano"}}, "cfg.hand_shape.sampler"},
           {"hand_shape", {{"pool", 0}}, "cfg.hand_shape.pool"},
           {"hand_shape", {{"radius", 1}}, "unknown key 'radius'"},
           {"handedness", {{"left_fraction", 1.5}}, "cfg.handedness.left_fraction"}}) {
    Json bad = {{"format", "handfit.dataset-config/1"}, {key, value}};
    try {
      DatasetConfigFromJson(bad, "cfg");
      ADD_FAILURE() << "accepted " << bad.dump();
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace handfit::dataset
