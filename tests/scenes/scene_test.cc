// Scene and rig files without GL: parsing, strict validation, rig geometry.

#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/units.h"
#include "scenes/render_scene.h"
#include "scenes/scene.h"
#include "tests/matchers.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

constexpr double kTolMm = 1e-9;
constexpr double kTolRad = 1e-12;

Json DefaultSceneJson() { return ReadJsonFile(std::string(HANDFIT_SCENES_DIR) + "/default.json"); }

// Expects SceneFromJson to throw std::invalid_argument whose message contains `needle`.
void ExpectSceneError(const Json& json, const std::string& needle) {
  try {
    SceneFromJson(json, "test scene", "");
    FAIL() << "expected std::invalid_argument containing '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr(needle));
  }
}

TEST(LoadSceneFile, DefaultSceneIsTheOpenHandOnTheDefaultRig) {
  const SceneSpec s = DefaultScene();
  EXPECT_EQ(s.name, "default");
  EXPECT_EQ(s.pose_source.gesture, "open");
  EXPECT_EQ(s.rig.camera1.width_px, 640);
  EXPECT_EQ(s.rig.camera1.height_px, 480);
  EXPECT_NEAR(s.rig.baseline_mm, 120.0, kTolMm);
  EXPECT_NEAR(s.rig.placement.distance_mm, 500.0, kTolMm);
  EXPECT_EQ(s.mesh, MeshKind::kProcedural);
  EXPECT_EQ(s.lighting.lights.size(), 2u);
  EXPECT_EQ(s.background.kind, Background::Kind::kGradient);
}

TEST(RigCalibration, BaselineAndConvergence) {
  const RigSpec rig = LoadRig("default");
  const StereoCalibration calib = RigCalibration(rig);
  EXPECT_NEAR(calib.BaselineMm(), 120.0, kTolMm);
  // Camera 2 is to the right of camera 1: its centre is at +x in camera-1 coordinates.
  const Eigen::Vector3d cam2_center_in_cam1 = -calib.R.transpose() * calib.T;
  EXPECT_GT(cam2_center_in_cam1.x(), 119.0);
  // "converge": both optical axes pass through the look-at point.
  const Eigen::Isometry3d cam1_from_world = Cam1FromWorld(rig);
  const Eigen::Vector3d look_in_cam1 = cam1_from_world * rig.placement.look_at_in_world;
  const Eigen::Vector3d look_in_cam2 = calib.Cam2FromCam1() * look_in_cam1;
  EXPECT_NEAR(look_in_cam1.x(), 0.0, 1e-9);
  EXPECT_NEAR(look_in_cam1.y(), 0.0, 1e-9);
  EXPECT_NEAR(look_in_cam2.x(), 0.0, 1e-9);
  EXPECT_NEAR(look_in_cam2.y(), 0.0, 1e-9);
  EXPECT_NEAR(rig.vergence_rad, 2 * std::atan(60.0 / 500.0), kTolRad);
}

TEST(CamFromWorldForPlacement, DefaultLooksAtThePalmWithFingersUp) {
  CameraPlacement p;
  const Eigen::Isometry3d cam_from_world = CamFromWorldForPlacement(p);
  // The camera sits on the volar side (+y) and looks along -y.
  const Eigen::Vector3d center = cam_from_world.inverse().translation();
  EXPECT_THAT(center, EigenNear(Eigen::Vector3d(70, 500, 0), kTolMm));
  // A point further along the fingers (+x) is higher in the image (smaller v).
  const Eigen::Vector3d a = cam_from_world * Eigen::Vector3d(70, 0, 0);
  const Eigen::Vector3d b = cam_from_world * Eigen::Vector3d(120, 0, 0);
  EXPECT_LT(b.y(), a.y());
  // The thumb side (+z, radial) is on the image's right for the palm view of a right hand.
  EXPECT_GT((cam_from_world * Eigen::Vector3d(70, 0, 30)).x(), a.x());
  EXPECT_NEAR(cam_from_world.linear().determinant(), 1.0, 1e-12);
}

TEST(SceneFromJson, ResolvedSceneRoundTrips) {
  const SceneSpec s = DefaultScene();
  const SceneSpec again = SceneFromJson(SceneToJson(s), "round trip", "");
  for (int i = 0; i < kNumDofs; ++i) EXPECT_NEAR(again.pose[i], s.pose[i], 1e-12) << DofNames()[i];
  EXPECT_EQ(SceneToJson(again), SceneToJson(s));
}

TEST(SceneFromJson, RandomPoseIsSeeded) {
  Json j = DefaultSceneJson();
  j["pose"] = {{"random", true}};
  j["seed"] = 7;
  const SceneSpec a = SceneFromJson(j, "a", "");
  const SceneSpec b = SceneFromJson(j, "b", "");
  j["seed"] = 8;
  const SceneSpec c = SceneFromJson(j, "c", "");
  EXPECT_EQ(a.pose.q, b.pose.q);
  EXPECT_NE(a.pose.q, c.pose.q);
}

TEST(SceneFromJson, UnknownGestureListsTheKnownOnes) {
  Json j = DefaultSceneJson();
  j["pose"] = {{"gesture", "jazz_hands"}};
  ExpectSceneError(j, "unknown gesture 'jazz_hands'");
  ExpectSceneError(j, "fist");
}

TEST(SceneFromJson, MissingKeysAreNamed) {
  for (const char* key : {"pose", "rig", "format"}) {
    Json j = DefaultSceneJson();
    j.erase(key);
    ExpectSceneError(j, key);
  }
}

TEST(SceneFromJson, UnknownKeyIsNamed) {
  Json j = DefaultSceneJson();
  j["marker_radius"] = 4;  // typo of marker_radius_mm
  ExpectSceneError(j, "marker_radius");
}

TEST(SceneFromJson, BadValuesAreNamed) {
  Json j = DefaultSceneJson();
  j["mesh"] = "lowpoly";
  ExpectSceneError(j, "lowpoly");
  j = DefaultSceneJson();
  j["background"] = {{"type", "plaid"}};
  ExpectSceneError(j, "plaid");
  j = DefaultSceneJson();
  j["hand_scale"] = 3.0;
  ExpectSceneError(j, "hand_scale");
  j = DefaultSceneJson();
  j["background"] = {{"type", "solid"}, {"color", {300, 0, 0}}};
  ExpectSceneError(j, "300");
}

TEST(RigFromJson, ZeroFocalLengthIsRejected) {
  Json rig = ReadJsonFile(RigDir() + "/default.json");
  rig["intrinsics"]["fx"] = 0.0;
  Json j = DefaultSceneJson();
  j["rig"] = rig;
  ExpectSceneError(j, "focal length");
  rig = ReadJsonFile(RigDir() + "/default.json");
  rig.erase("baseline_mm");
  j["rig"] = rig;
  ExpectSceneError(j, "baseline_mm");
}

TEST(LoadRig, UnknownRigListsTheKnownOnes) {
  try {
    LoadRig("imax");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("default"));
  }
}

TEST(RigFromJson, FieldOfViewGivesFocalLength) {
  Json rig = ReadJsonFile(RigDir() + "/default.json");
  rig["intrinsics"] = {{"hfov_deg", 90.0}};
  const RigSpec r = RigFromJson(rig, "fov rig");
  EXPECT_NEAR(r.camera1.fx_px, 320.0, 1e-9);
  EXPECT_NEAR(r.camera1.cx_px, 319.5, 1e-12);
}

TEST(LoadSceneFile, MissingFileNamesIt) {
  EXPECT_THROW(LoadSceneFile("/nonexistent/scene.json"), std::runtime_error);
}

TEST(ParseExtraView, NamesTheChoices) {
  EXPECT_EQ(ParseExtraView("three-quarter"), ExtraView::kThreeQuarter);
  try {
    ParseExtraView("top");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("three-quarter"));
  }
}

}  // namespace
}  // namespace handfit
