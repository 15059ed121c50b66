#include "dataset/dataset_config.h"

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/units.h"

namespace handfit::dataset {
namespace {

using ::testing::HasSubstr;

Json MinimalConfig() { return {{"format", "handfit.dataset-config/1"}}; }

// Expects DatasetConfigFromJson to throw std::invalid_argument with all `parts` in the message.
void ExpectRejected(const Json& json, const std::vector<std::string>& parts) {
  try {
    DatasetConfigFromJson(json, "cfg");
    FAIL() << "accepted " << json.dump();
  } catch (const std::invalid_argument& e) {
    for (const auto& p : parts) EXPECT_THAT(e.what(), HasSubstr(p)) << json.dump();
  }
}

TEST(LoadDatasetConfig, DefaultConfigLoads) {
  const DatasetConfig c = LoadDatasetConfig(DefaultConfigPath());
  EXPECT_EQ(c.name, "default");
  EXPECT_EQ(c.pose.gestures.size(), 9u);
  EXPECT_EQ(c.rig.resolutions.front()[0], 640);
  EXPECT_EQ(c.output.png_compression, 1);
}

TEST(DatasetConfigFromJson, DefaultsWhenOnlyFormatIsGiven) {
  const DatasetConfig c = DatasetConfigFromJson(MinimalConfig(), "cfg");
  EXPECT_EQ(c.seed, 1u);
  EXPECT_DOUBLE_EQ(c.rig.distance_mm.lo, 420.0);
}

TEST(DatasetConfigFromJson, DegreesBecomeRadians) {
  Json j = MinimalConfig();
  j["rig"] = {{"azimuth_deg", {-90, 90}}};
  const DatasetConfig c = DatasetConfigFromJson(j, "cfg");
  EXPECT_NEAR(c.rig.azimuth_rad.hi, kPi / 2, 1e-12);
}

TEST(DatasetConfigFromJson, ConfigToJsonReadsBackToTheSameHash) {
  const DatasetConfig c = LoadDatasetConfig(DefaultConfigPath());
  const DatasetConfig again = DatasetConfigFromJson(ConfigToJson(c), "again");
  EXPECT_EQ(ConfigToJson(again).dump(), ConfigToJson(c).dump());
  EXPECT_EQ(ConfigHash(again), ConfigHash(c));
  EXPECT_EQ(ConfigHash(c).rfind("sha256:", 0), 0u);
}

TEST(DatasetConfigFromJson, HashChangesWithTheSeed) {
  Json j = MinimalConfig();
  j["seed"] = 2;
  EXPECT_NE(ConfigHash(DatasetConfigFromJson(j, "a")), ConfigHash(DatasetConfigFromJson(MinimalConfig(), "b")));
}

TEST(DatasetConfigFromJson, RejectsUnknownTopLevelKey) {
  Json j = MinimalConfig();
  j["lighting"] = Json::object();
  ExpectRejected(j, {"unknown key 'lighting'"});
}

TEST(DatasetConfigFromJson, RejectsUnknownNestedKey) {
  Json j = MinimalConfig();
  j["rig"] = {{"distance", {400, 500}}};
  ExpectRejected(j, {"cfg.rig", "unknown key 'distance'"});
}

TEST(DatasetConfigFromJson, RejectsNegativeCount) {
  Json j = MinimalConfig();
  j["lights"] = {{"count", {-1, 2}}};
  ExpectRejected(j, {"cfg.lights.count", "-1"});
}

TEST(DatasetConfigFromJson, RejectsNegativeWeight) {
  Json j = MinimalConfig();
  j["background"] = {{"noise_weight", -1}};
  ExpectRejected(j, {"cfg.background.noise_weight", "-1"});
}

TEST(DatasetConfigFromJson, RejectsImpossibleRange) {
  Json j = MinimalConfig();
  j["rig"] = {{"distance_mm", {600, 400}}};
  ExpectRejected(j, {"cfg.rig.distance_mm", "lo 600 > hi 400"});
}

TEST(DatasetConfigFromJson, RejectsValueOutsideAdmissibleInterval) {
  Json j = MinimalConfig();
  j["markers"] = {{"remove_probability", 1.5}};
  ExpectRejected(j, {"cfg.markers.remove_probability", "1.5"});
  Json k = MinimalConfig();
  k["hand_scale"] = {{"uniform", {0.2, 1.0}}};
  ExpectRejected(k, {"cfg.hand_scale.uniform", "0.2"});
}

TEST(DatasetConfigFromJson, RejectsWrongFormatAndTypes) {
  ExpectRejected({{"format", "handfit.scene/1"}}, {"format", "handfit.dataset-config/1"});
  Json j = MinimalConfig();
  j["rig"] = {{"baseline_mm", "wide"}};
  ExpectRejected(j, {"cfg.rig.baseline_mm", "\"wide\""});
  Json k = MinimalConfig();
  k["seed"] = -3;
  ExpectRejected(k, {"cfg.seed", "-3"});
}

TEST(DatasetConfigFromJson, RejectsUnknownGestureListingTheKnownOnes) {
  Json j = MinimalConfig();
  j["pose"] = {{"gestures", {"fist", "wave"}}};
  ExpectRejected(j, {"cfg.pose.gestures", "'wave'", "fist"});
}

TEST(DatasetConfigFromJson, RejectsBadResolutionAndMsaa) {
  Json j = MinimalConfig();
  j["rig"] = {{"resolutions", {{0, 480}}}};
  ExpectRejected(j, {"cfg.rig.resolutions", "0x480"});
  Json k = MinimalConfig();
  k["render"] = {{"msaa_samples", 3}};
  ExpectRejected(k, {"cfg.render.msaa_samples", "3"});
}

TEST(DatasetConfigFromJson, ImageBackgroundNeedsAFolder) {
  Json j = MinimalConfig();
  j["background"] = {{"image_weight", 1}};
  ExpectRejected(j, {"image_dir"});
  j["background"]["image_dir"] = "/nonexistent/folder";
  ExpectRejected(j, {"cfg.background.image_dir", "/nonexistent/folder"});
}

}  // namespace
}  // namespace handfit::dataset
