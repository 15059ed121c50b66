#include "hand/pose_io.h"

#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/units.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

Json ValidPoseJson() { return ReadJsonFile(GestureDir() + "/fist.json"); }

std::string ErrorOf(const Json& json) {
  const HandModel model;
  try {
    PoseFromJson(model, json, "test");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(Gestures, AtLeastNineLoadAndLieWithinLimits) {
  const HandModel model;
  const std::vector<std::string> names = GestureNames();
  EXPECT_GE(names.size(), 9u);
  for (const std::string& name : names) {
    const HandPose pose = LoadGesture(model, name);
    EXPECT_TRUE(IsWithinLimits(model, pose)) << name;
    EXPECT_LT(ConstraintViolationRad(model, pose), 1e-12) << name;
  }
}

TEST(Gestures, AreDistinct) {
  const HandModel model;
  const std::vector<std::string> names = GestureNames();
  for (size_t i = 0; i < names.size(); ++i) {
    for (size_t j = i + 1; j < names.size(); ++j) {
      const HandPose a = LoadGesture(model, names[i]);
      const HandPose b = LoadGesture(model, names[j]);
      double max_diff = 0;
      for (int d = 0; d < kNumDofs; ++d) max_diff = std::max(max_diff, std::abs(a[d] - b[d]));
      EXPECT_GT(RadToDeg(max_diff), 20.0) << names[i] << " vs " << names[j];
    }
  }
}

TEST(LoadGesture, UnknownNameListsTheKnownOnes) {
  const HandModel model;
  try {
    LoadGesture(model, "jazz_hands");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown gesture 'jazz_hands'"));
    EXPECT_THAT(e.what(), HasSubstr("fist"));
  }
}

TEST(PoseFromJson, RejectsAMissingJoint) {
  Json j = ValidPoseJson();
  j["angles_deg"].erase("ring_pip");
  EXPECT_THAT(ErrorOf(j), HasSubstr("missing joint 'ring_pip'"));
}

TEST(PoseFromJson, RejectsAWrongType) {
  Json j = ValidPoseJson();
  j["angles_deg"]["ring_pip"] = "ninety";
  EXPECT_THAT(ErrorOf(j), HasSubstr("'ring_pip' must be a number"));
}

TEST(PoseFromJson, RejectsAnAngleOutOfRange) {
  Json j = ValidPoseJson();
  j["angles_deg"]["index_pip"] = 120;
  EXPECT_THAT(ErrorOf(j), HasSubstr("index_pip angle 120"));
}

TEST(PoseFromJson, RejectsAnUnknownJointOrKey) {
  Json j = ValidPoseJson();
  j["angles_deg"]["index_knuckle"] = 3;
  EXPECT_THAT(ErrorOf(j), HasSubstr("unknown joint 'index_knuckle'"));
  Json k = ValidPoseJson();
  k["colour"] = "blue";
  EXPECT_THAT(ErrorOf(k), HasSubstr("unknown key 'colour'"));
}

TEST(PoseFromJson, RejectsAnInconsistentDependentAngle) {
  Json j = ValidPoseJson();
  j["angles_deg"]["index_dip"] = 10;
  EXPECT_THAT(ErrorOf(j), HasSubstr("'index_dip' = 10 deg violates its constraint"));
}

TEST(PoseFromJson, RoundTripsThroughPoseToJson) {
  const HandModel model;
  HandPose pose = LoadGesture(model, "ok");
  pose[kWristTx] = 12.5;
  pose[kWristRy] = DegToRad(-20);
  const HandPose back = PoseFromJson(model, PoseToJson(pose, "ok"), "round trip");
  for (int d = 0; d < kNumDofs; ++d) EXPECT_NEAR(back[d], pose[d], 1e-12) << DofNames()[d];
}

TEST(PoseCli, WritesMarkersWhoseTipDistancesMatchTheDimensions) {
  const auto dir = testing::CreateTestDir();
  const std::string out = (dir / "open.json").string();
  const testing::CliResult r = testing::RunCli("pose --gesture open --markers-out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json j = ReadJsonFile(out);
  ASSERT_EQ(j["markers"].size(), 7u);
  ASSERT_EQ(j["keypoints"].size(), 21u);
  auto kp = [&](const char* name) {
    const Json& v = j["keypoints"][name];
    return Eigen::Vector3d(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
  };
  // The open hand is nearly straight (5 deg joints): tip-to-MP distances are just below l_i.
  EXPECT_NEAR((kp("middle_tip") - kp("middle_mcp")).norm(), 103.9, 1.0);
  EXPECT_LT((kp("middle_tip") - kp("middle_mcp")).norm(), 103.9);
}

TEST(PoseCli, BadPoseFilesGiveAClearErrorAndNonZeroExit) {
  const auto dir = testing::CreateTestDir();
  Json j = ValidPoseJson();
  j["angles_deg"].erase("thumb_ip");
  const std::string bad = (dir / "bad.json").string();
  std::ofstream(bad) << j.dump();
  testing::CliResult r = testing::RunCli("pose --angles " + bad + " --markers-out " + (dir / "m.json").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("missing joint 'thumb_ip'"));
  std::ofstream(dir / "broken.json") << "{ not json";
  r = testing::RunCli("pose --angles " + (dir / "broken.json").string() + " --markers-out " + (dir / "m.json").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("malformed JSON"));
  r = testing::RunCli("pose --gesture nope --markers-out " + (dir / "m.json").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("unknown gesture 'nope'"));
  r = testing::RunCli("pose --angles " + (dir / "absent.json").string() + " --markers-out " + (dir / "m.json").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("cannot open"));
}

}  // namespace
}  // namespace handfit
