#include "hand/hand_shape.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_file.h"
#include "hand/hand_mesh.h"
#include "hand/hand_model.h"
#include "hand/kinematics.h"
#include "tests/matchers.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

constexpr double kTolMm = 1e-9;

// The model as it was built before hand shapes existed (the Appendix A lengths split
// 0.50 : 0.30 : 0.20 and 0.55 : 0.45, the thumb base yaw as a literal), for the bit-for-bit check.
struct LegacyFinger {
  double mp_to_tip_mm;
  std::array<double, 3> proportions;
};
constexpr std::array<LegacyFinger, kNumFingers> kLegacy = {{{60.0, {0.55, 0.45, 0.0}},
                                                            {88.0, {0.50, 0.30, 0.20}},
                                                            {103.9, {0.50, 0.30, 0.20}},
                                                            {93.0, {0.50, 0.30, 0.20}},
                                                            {77.0, {0.50, 0.30, 0.20}}}};

HandPose RandomPose(const HandModel& model, Rng& rng) {
  HandPose pose = SampleFingerPose(model, rng);
  pose[kWristTx] = UniformReal(rng, -50, 50);
  pose[kWristTy] = UniformReal(rng, -50, 50);
  pose[kWristTz] = UniformReal(rng, 300, 500);
  pose[kWristRx] = UniformReal(rng, -kPi, kPi);
  pose[kWristRy] = UniformReal(rng, -1.5, 1.5);
  pose[kWristRz] = UniformReal(rng, -kPi, kPi);
  return pose;
}

TEST(HandShape, DefaultIsTheFittersHandBitForBit) {
  const HandModel model;
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    const auto& rows = model.Rows(f);
    const double length = kLegacy[i].mp_to_tip_mm * 1.0;
    if (f == Finger::kThumb) {
      EXPECT_EQ(rows[1].a_mm, 1.0 * 46.0);
      EXPECT_EQ(rows[3].a_mm, length * 0.55);
      EXPECT_EQ(rows[4].a_mm, length * 0.45);
      EXPECT_EQ(DegToRad(HandShape::Default().thumb_base_yaw_deg), -0.17453292519943295);
    } else {
      for (int j = 0; j < 3; ++j) EXPECT_EQ(rows[2 + j].a_mm, length * kLegacy[i].proportions[j]) << FingerName(f);
    }
  }
  EXPECT_EQ(model.WristMarkerInWrist(), Eigen::Vector3d(0, 14, 0));
  EXPECT_EQ(model.PalmMarkerInWrist(), Eigen::Vector3d(50, 14, -2));
  EXPECT_EQ(model.TipMarkerOffsetMm(), 5.0);
  EXPECT_EQ(model.WristFromBase(Finger::kMiddle).translation(), Eigen::Vector3d(8, 0, 0));
  EXPECT_NO_THROW(HandShape::Default().Check());
}

TEST(HandFile, ShippedDefaultIsTheDefaultShapeAndItsOwnSerialisation) {
  const HandFile file = ReadHandFile(DefaultHandFilePath());
  EXPECT_TRUE(file.shape == HandShape::Default());
  EXPECT_EQ(file.side, Side::kRight);
  std::ifstream in(DefaultHandFilePath());
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), HandFileText(file));
}

TEST(HandFile, RoundTripIsExact) {
  HandFile file;
  file.name = "perturbed";
  file.side = Side::kLeft;
  Rng rng(3);
  for (auto& phalanges : file.shape.phalanx_mm) {
    for (double& p : phalanges) p *= 1.0 + 0.1 * UniformReal(rng, -1, 1);
  }
  file.shape.mcp_in_wrist[3].y() = 1.0 / 3.0;
  file.calibration = {{"frames", 200}};
  const std::filesystem::path dir = testing::CreateTestDir();
  WriteHandFile((dir / "hand.json").string(), file);
  const HandFile back = ReadHandFile((dir / "hand.json").string());
  EXPECT_TRUE(back.shape == file.shape);
  EXPECT_EQ(back.side, Side::kLeft);
  EXPECT_EQ(back.name, "perturbed");
  EXPECT_EQ(back.calibration, file.calibration);
}

struct Corruption {
  std::string name;
  std::string json_pointer;  // where to write `value` ("" = nothing)
  Json value;
  std::string remove;  // a top-level key to delete
  std::vector<std::string> message_parts;
  std::string json_pointer2 = "";  // a second write, for rules that relate two fields
  Json value2 = nullptr;
};

class HandFileRefuses : public ::testing::TestWithParam<Corruption> {};

TEST_P(HandFileRefuses, NamingTheFieldAndRange) {
  const Corruption& c = GetParam();
  HandFile file;
  file.name = "default";
  Json json = HandFileToJson(file);
  if (!c.remove.empty()) json.erase(c.remove);
  if (!c.json_pointer.empty()) json[Json::json_pointer(c.json_pointer)] = c.value;
  if (!c.json_pointer2.empty()) json[Json::json_pointer(c.json_pointer2)] = c.value2;
  try {
    HandFileFromJson(json, "hand file 'x.json'");
    FAIL() << "accepted " << c.name;
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("hand file 'x.json'"));
    for (const std::string& part : c.message_parts) EXPECT_THAT(e.what(), HasSubstr(part)) << c.name;
  }
}

INSTANTIATE_TEST_SUITE_P(
    EveryField, HandFileRefuses,
    ::testing::Values(
        Corruption{"format", "/format", "handfit.hand/2", "", {"unsupported format", "handfit.hand/1"}},
        Corruption{"units_cm", "/units", "cm", "", {"units \"cm\"", "millimetres"}},
        Corruption{"unknown_key", "/scale", 1.0, "", {"unknown key 'scale'"}},
        Corruption{"missing_side", "", Json(), "side", {"missing 'side'"}},
        Corruption{"bad_side", "/side", "both", "", {"unknown hand 'both'"}},
        Corruption{"phalanx_in_cm",
                   "/phalanges_mm/index/0",
                   4.4,
                   "",
                   {"phalanges_mm.index[0] (proximal) = 4.4 mm outside [20, 70] mm"}},
        Corruption{"phalanx_not_number", "/phalanges_mm/ring/2", "long", "", {"phalanges_mm.ring[2] must be a number"}},
        Corruption{"phalanx_null", "/phalanges_mm/thumb/1", nullptr, "", {"phalanges_mm.thumb[1] must be a number"}},
        Corruption{"phalanx_two_values",
                   "/phalanges_mm/little",
                   Json::array({30, 20}),
                   "",
                   {"phalanges_mm.little must be an array of 3 numbers"}},
        Corruption{"thumb_metacarpal",
                   "/phalanges_mm/thumb/0",
                   90.0,
                   "",
                   {"phalanges_mm.thumb[0] (metacarpal) = 90 mm outside [25, 70] mm"}},
        Corruption{"missing_finger", "/mcp_in_wrist_mm", Json{{"index", {90, 0, 22}}}, "", {"missing 'middle'"}},
        Corruption{"mcp_far",
                   "/mcp_in_wrist_mm/ring/0",
                   300.0,
                   "",
                   {"mcp_in_wrist_mm.ring[0] (x) = 300 mm outside [50, 140]"}},
        Corruption{"middle_mcp_off_axis", "/mcp_in_wrist_mm/middle/2", 3.0, "", {"mcp_in_wrist_mm.middle", "x axis"}},
        Corruption{"index_mcp_off_plane", "/mcp_in_wrist_mm/index/1", 2.0, "", {"mcp_in_wrist_mm.index y = 2", "roll"}},
        Corruption{
            "mirrored_palm", "/mcp_in_wrist_mm/index/2", -22.0, "", {"out of order", "index > 0 > ring > little"}},
        Corruption{"short_metacarpal",
                   "/cmc_in_wrist_mm/little/0",
                   39.0,
                   "",
                   {"little metacarpal runs 16 mm"},
                   "/mcp_in_wrist_mm/little/0",
                   55.0},
        Corruption{"yaw", "/thumb_base_yaw_deg", 90.0, "", {"thumb_base_yaw_deg = 90 deg outside [-60, 40] deg"}},
        Corruption{"narrow_palm", "/palm_width_mm", 55.0, "", {"palm_width_mm = 55 is narrower"}},
        Corruption{"short_palm", "/palm_length_mm", 80.0, "", {"palm_length_mm = 80 ends before the middle MP"}},
        Corruption{"site_inside_hand",
                   "/marker_sites_mm/palm/1",
                   0.0,
                   "",
                   {"marker_sites_mm.palm[1] (y) = 0 mm outside [5, 30]"}},
        Corruption{"tip_offset",
                   "/marker_sites_mm/tip_offset",
                   -1.0,
                   "",
                   {"marker_sites_mm.tip_offset = -1 mm outside [0, 50]"}},
        Corruption{
            "sites_swapped", "/marker_sites_mm/wrist/0", 40.0, "", {"marker_sites_mm.wrist[0] (x) = 40 mm outside"}}),
    [](const ::testing::TestParamInfo<Corruption>& param_info) { return param_info.param.name; });

TEST(HandFile, MissingOrMalformedFileNamesThePath) {
  EXPECT_THAT([] { ReadHandFile("/nonexistent/hand.json"); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("/nonexistent/hand.json")));
  const std::filesystem::path dir = testing::CreateTestDir();
  std::ofstream((dir / "bad.json").string()) << "[1, 2";
  EXPECT_THROW(ReadHandFile((dir / "bad.json").string()), std::runtime_error);
}

// A left hand is the mirror image of the right hand through the wrist frame's x-y plane: for the
// same pose, every keypoint and marker site mirrors (in the wrist frame), every frame is proper.
TEST(LeftHand, KinematicsMirrorTheRightHand) {
  HandShape shape = HandShape::Default();
  shape.mcp_in_wrist[4].y() = 2.5;  // an arched palm, so that the check is not symmetric by accident
  const HandModel right(shape), left(shape, HandScale(), Side::kLeft);
  Rng rng(11);
  for (int trial = 0; trial < 50; ++trial) {
    const HandPose pose = RandomPose(right, rng);
    const HandKinematics kr = ForwardKinematics(right, pose), kl = ForwardKinematics(left, pose);
    const Eigen::Isometry3d wrist_from_world = pose.WorldFromWrist().inverse();
    for (int k = 0; k < kNumKeypoints; ++k) {
      ASSERT_THAT(wrist_from_world * kl.keypoints[k],
                  EigenNear(MirrorPoint(wrist_from_world * kr.keypoints[k]), kTolMm));
    }
    for (int m = 0; m < kNumMarkers; ++m) {
      ASSERT_THAT(wrist_from_world * kl.markers[m], EigenNear(MirrorPoint(wrist_from_world * kr.markers[m]), kTolMm));
    }
    for (int i = 0; i < kNumFrames; ++i) ASSERT_NEAR(kl.world_from_frame[i].linear().determinant(), 1.0, 1e-12);
  }
  // The thumb is on the other side: radial is +z for the right hand, -z for the left.
  const HandKinematics rest = ForwardKinematics(left, HandPose());
  EXPECT_LT(rest.keypoints[TipKeypoint(Finger::kThumb)].z(), 0.0);
  EXPECT_EQ(left.OnSide(Side::kRight).Rows(Finger::kIndex)[1].alpha_rad, right.Rows(Finger::kIndex)[1].alpha_rad);
}

TEST(LeftHand, MeshIsTheMirroredRightMesh) {
  const HandModel right, left(HandShape::Default(), HandScale(), Side::kLeft);
  const HandMeshModel mr = BuildHandMesh(right, DefaultPalette()), ml = BuildHandMesh(left, DefaultPalette());
  ASSERT_EQ(mr.rest_positions.size(), ml.rest_positions.size());
  Rng rng(2);
  const HandPose pose = RandomPose(right, rng);
  const Mesh posed_r = PoseHandMesh(mr, ForwardKinematics(right, pose));
  const Mesh posed_l = PoseHandMesh(ml, ForwardKinematics(left, pose));
  const Eigen::Isometry3f wrist_from_world = pose.WorldFromWrist().inverse().cast<float>();
  double max_error_mm = 0.0;
  for (size_t v = 0; v < mr.NumSkinVertices(); ++v) {  // the marker balls are spheres either way
    const Eigen::Vector3f pr = wrist_from_world * posed_r.positions[v];
    const Eigen::Vector3f pl = wrist_from_world * posed_l.positions[v];
    max_error_mm = std::max<double>(max_error_mm, (pl - Eigen::Vector3f(pr.x(), pr.y(), -pr.z())).norm());
  }
  EXPECT_LT(max_error_mm, 1e-3);
  // Outward orientation: the enclosed volume (divergence theorem) is positive and equal.
  const auto volume = [](const Mesh& mesh, size_t skin_triangles) {
    double v = 0.0;
    for (size_t t = 0; t < skin_triangles; ++t) {
      const Eigen::Vector3i& tri = mesh.triangles[t];
      v += mesh.positions[tri[0]].cast<double>().dot(
               mesh.positions[tri[1]].cast<double>().cross(mesh.positions[tri[2]].cast<double>())) /
           6.0;
    }
    return v;
  };
  const double vr = volume(posed_r, mr.triangles.size()), vl = volume(posed_l, ml.triangles.size());
  EXPECT_GT(vr, 1e5);
  EXPECT_NEAR(vl, vr, 1e-4 * vr);
}

TEST(SideFromName, RefusesOtherNames) {
  EXPECT_EQ(SideFromName("left"), Side::kLeft);
  EXPECT_EQ(SideName(Side::kRight), "right");
  EXPECT_THAT([] { SideFromName("Left"); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("right or left")));
}

}  // namespace
}  // namespace handfit
