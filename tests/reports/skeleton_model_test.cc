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
    c.truth_in_cam1[k] = Eigen::Vector3d(10.0 * k, -5.0 * k, 500.0 + k);
  }
  std::array<Eigen::Vector3d, kNumKeypoints> fit = c.truth_in_cam1;
  for (Eigen::Vector3d& p : fit) p += Eigen::Vector3d(3, 0, 0);
  c.fit_in_cam1 = fit;
  c.measured_markers_in_cam1[kPalmMarker] = Eigen::Vector3d(1, 2, 480);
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
  c.fit_in_cam1.reset();
  int fit = 0;
  Centroid(SkeletonCaseMesh(c), kLabelFitSkeleton, &fit);
  EXPECT_EQ(fit, 0);
}

TEST(SkeletonCaseMesh, NonFinitePointIsAnError) {
  SkeletonCase c = MakeCase();
  c.truth_in_cam1[3].x() = NAN;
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
  EXPECT_THROW(WriteSkeletonCase(dir, SkeletonCase{"../x", "", {}, {}, {}}), std::invalid_argument);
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
