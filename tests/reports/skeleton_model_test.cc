// The 3-D view's models: the skeleton mesh in the viewer's frame, its glTF round trip through
// assimp, and the base64 the page embeds.

#include "reports/skeleton_model.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "hand/mesh_io.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

constexpr double kTolMm = 1e-3;  // glTF stores float metres

SkeletonCase MakeCase() {
  SkeletonCase c;
  c.name = "case";
  c.caption = "a case";
  for (int k = 0; k < kNumKeypoints; ++k) {
    c.truth_mm[k] = Eigen::Vector3d(10.0 * k, -5.0 * k, 500.0 + k);
  }
  Keypoints3d fit = c.truth_mm;
  for (Eigen::Vector3d& p : fit) p += Eigen::Vector3d(3, 0, 0);
  c.fits_mm.push_back(fit);
  c.markers_mm[kPalmMarker] = Eigen::Vector3d(1, 2, 480);
  return c;
}

// The vertices of `label`, and their centroid.
Eigen::Vector3d Centroid(const Mesh& mesh, uint8_t label, int* count) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  *count = 0;
  for (size_t v = 0; v < mesh.positions.size(); ++v) {
    if (mesh.labels[v] != label) continue;
    sum += mesh.positions[v].cast<double>();
    ++*count;
  }
  return *count > 0 ? Eigen::Vector3d(sum / *count) : sum;
}

TEST(SkeletonCaseMesh, TruthFitAndMarkersInTheViewersFrame) {
  const SkeletonCase c = MakeCase();
  const Mesh mesh = SkeletonCaseMesh(c);
  int truth = 0, fit = 0, palm = 0, wrist = 0;
  Centroid(mesh, kLabelTruthSkeleton, &truth);
  Centroid(mesh, kLabelFitSkeleton, &fit);
  const Eigen::Vector3d palm_centre = Centroid(mesh, kLabelFirstMarker + kPalmMarker, &palm);
  Centroid(mesh, kLabelFirstMarker + kWristMarker, &wrist);
  EXPECT_GT(truth, 0);
  EXPECT_EQ(truth, fit);  // the same skeleton, moved
  EXPECT_GT(palm, 0);
  EXPECT_EQ(wrist, 0);  // not triangulated: not drawn
  // The marker sphere is centred on (x, -y, -z) of its camera-1 position.
  EXPECT_NEAR((palm_centre - Eigen::Vector3d(1, -2, -480)).norm(), 0.0, kTolMm);
  // Every vertex finite, every normal of unit length.
  for (size_t v = 0; v < mesh.positions.size(); ++v) {
    ASSERT_TRUE(mesh.positions[v].allFinite());
    ASSERT_NEAR(mesh.normals[v].norm(), 1.0f, 1e-4f);
  }
}

TEST(SkeletonCaseMesh, FailedFitDrawsTheTruthOnly) {
  SkeletonCase c = MakeCase();
  c.fits_mm[0].reset();
  int fit = 0;
  Centroid(SkeletonCaseMesh(c), kLabelFitSkeleton, &fit);
  EXPECT_EQ(fit, 0);
}

// A marker-only case is in the unposed hand's wrist frame (x distal, y volar, z radial): drawn as
// (z, x, y), fingers up and the palm towards the first view (+z in glTF).
TEST(SkeletonCaseMesh, WorldFrameShowsThePalmWithTheFingersUp) {
  SkeletonCase c = MakeCase();
  c.frame = CaseFrame::kWorld;
  c.markers_mm[kPalmMarker] = Eigen::Vector3d(80, 15, -4);
  int palm = 0;
  const Eigen::Vector3d centre = Centroid(SkeletonCaseMesh(c), kLabelFirstMarker + kPalmMarker, &palm);
  EXPECT_GT(palm, 0);
  EXPECT_NEAR((centre - Eigen::Vector3d(-4, 80, 15)).norm(), 0.0, kTolMm);
}

// A second fit (the hands section: default and calibrated hand) gets its own label; a third is an error.
TEST(SkeletonCaseMesh, SecondFitHasItsOwnLabel) {
  SkeletonCase c = MakeCase();
  Keypoints3d second = c.truth_mm;
  for (Eigen::Vector3d& p : second) p += Eigen::Vector3d(0, 7, 0);
  c.fits_mm.push_back(second);
  const Mesh mesh = SkeletonCaseMesh(c);
  int truth = 0, first = 0, other = 0;
  const Eigen::Vector3d t = Centroid(mesh, kLabelTruthSkeleton, &truth);
  Centroid(mesh, kLabelFitSkeleton, &first);
  const Eigen::Vector3d o = Centroid(mesh, kLabelFitSkeleton + 1, &other);
  EXPECT_EQ(first, truth);
  EXPECT_EQ(other, truth);
  EXPECT_NEAR((o - t - Eigen::Vector3d(0, -7, 0)).norm(), 0.0, kTolMm);  // camera 1's y is down
  c.fits_mm.push_back(second);
  EXPECT_THROW(SkeletonCaseMesh(c), std::invalid_argument);
}

TEST(SkeletonCaseMesh, NonFinitePointIsAnError) {
  SkeletonCase c = MakeCase();
  c.truth_mm[3].x() = NAN;
  EXPECT_THROW(SkeletonCaseMesh(c), std::invalid_argument);
}

TEST(WriteSkeletonCase, GlbRoundTripsThroughAssimpAndIsEmbedded) {
  const std::filesystem::path dir = testing::CreateTestDir();
  const SkeletonCase c = MakeCase();
  const HtmlModel model = WriteSkeletonCase(dir, c);
  EXPECT_EQ(model.src, "models/case.glb");
  EXPECT_EQ(model.caption, "a case");
  const Mesh back = ImportMesh((dir / model.src).string());
  const Mesh mesh = SkeletonCaseMesh(c);
  EXPECT_EQ(back.triangles.size(), mesh.triangles.size());
  int palm = 0;
  EXPECT_NEAR((Centroid(back, kLabelFirstMarker + kPalmMarker, &palm) - Eigen::Vector3d(1, -2, -480)).norm(), 0.0,
              kTolMm);
  std::ifstream in(dir / model.src, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  EXPECT_EQ(model.data_uri, "data:model/gltf-binary;base64," + Base64(bytes.str()));
  EXPECT_EQ(bytes.str().substr(0, 4), "glTF");
  EXPECT_THROW(WriteSkeletonCase(dir, SkeletonCase{"../x", "", CaseFrame::kCamera1, {}, {}, {}}),
               std::invalid_argument);
}

TEST(Base64, Rfc4648Vectors) {
  EXPECT_EQ(Base64(""), "");
  EXPECT_EQ(Base64("f"), "Zg==");
  EXPECT_EQ(Base64("fo"), "Zm8=");
  EXPECT_EQ(Base64("foo"), "Zm9v");
  EXPECT_EQ(Base64("foob"), "Zm9vYg==");
  EXPECT_EQ(Base64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(Base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64(std::string("\xff\x00\x10", 3)), "/wAQ");
}

}  // namespace
}  // namespace handfit
