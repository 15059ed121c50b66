// Exact spheres (Mesh::spheres), ray-cast by the renderer: against a CPU ray cast of the same
// pixel centres (mask and depth), against finely tessellated spheres (RGB under MSAA), the
// icosphere reference option, the boxed MSAA pass, and bad input.

#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/camera.h"
#include "hand/hand_mesh.h"
#include "renderer/renderer.h"
#include "tests/matchers.h"
#include "tests/renderer/test_meshes.h"

namespace handfit {
namespace {

class SphereImpostorGl : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!OsMesaAvailable()) GTEST_SKIP() << "OSMesa context creation failed: GL tests skipped";
  }
};

CameraIntrinsics MakeCamera(bool distorted) {
  CameraIntrinsics c = testing::SmallTestCamera();
  if (distorted) c.distortion = {-0.25, 0.08, 0.001, -0.0015, 0.0};
  return c;
}

// Spheres in the centre, near the corners (where the distortion bends most) and overlapping
// one another, in front of a box.
Mesh Scene() {
  Mesh mesh;
  testing::AppendBox(mesh, Eigen::Vector3d(0, 0, 560), Eigen::Vector3d(60, 45, 10), kLabelHand, {200, 150, 120});
  const auto add = [&mesh](Eigen::Vector3f center, float radius, uint8_t marker, std::array<uint8_t, 3> color) {
    mesh.spheres.push_back({center, radius, color, static_cast<uint8_t>(kLabelFirstMarker + marker)});
  };
  add({-40, -30, 500}, 12.0f, 0, {255, 213, 0});
  add({35, 25, 480}, 10.0f, 3, {94, 255, 0});
  add({41, 17, 488}, 10.0f, 4, {0, 120, 255});  // overlaps marker 3 (behind it)
  add({-150, -110, 470}, 14.0f, 1, {255, 0, 90});
  add({145, 105, 460}, 12.0f, 2, {0, 200, 200});
  return mesh;
}

// The ray of pixel centre (u, v), unit, through the lens model.
Eigen::Vector3d PixelRay(const CameraIntrinsics& camera, int u, int v) {
  const Eigen::Vector2d xy =
      UndistortNormalized(camera, Eigen::Vector2d((u - camera.cx_px) / camera.fx_px, (v - camera.cy_px) / camera.fy_px));
  return Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
}

// Nearest intersection of the unit ray d with the sphere, along the ray; nullopt on a miss.
std::optional<double> RaySphere(const Eigen::Vector3d& d, const MeshSphere& s) {
  const Eigen::Vector3d c = s.center.cast<double>();
  const double h2 = double(s.radius_mm) * s.radius_mm - c.cross(d).squaredNorm();
  if (h2 < 0) return std::nullopt;
  return d.dot(c) - std::sqrt(h2);
}

struct RayCastComparison {
  int sphere_pixels = 0;   // pixels the CPU ray cast gives to a sphere
  int label_mismatch = 0;  // pixels whose rendered label differs from the ray cast's (spheres vs rest)
  double max_depth_error_mm = 0.0;
};

// Renders the scene's spheres alone and compares every pixel with the CPU ray cast.
RayCastComparison CompareWithRayCast(Renderer& renderer, const CameraIntrinsics& camera) {
  Mesh spheres;
  spheres.spheres = Scene().spheres;
  const RenderedView view = renderer.Render(spheres, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  RayCastComparison r;
  for (int v = 0; v < camera.height_px; ++v) {
    for (int u = 0; u < camera.width_px; ++u) {
      const Eigen::Vector3d d = PixelRay(camera, u, v);
      double nearest = std::numeric_limits<double>::infinity();
      uint8_t label = kLabelBackground;
      for (const MeshSphere& s : spheres.spheres) {
        const std::optional<double> t = RaySphere(d, s);
        if (t && *t < nearest) {
          nearest = *t;
          label = s.label;
        }
      }
      const uint8_t rendered = *view.mask.Pixel(u, v);
      if (label != kLabelBackground) ++r.sphere_pixels;
      if (rendered != label) {
        ++r.label_mismatch;
      } else if (label != kLabelBackground) {
        r.max_depth_error_mm = std::max(r.max_depth_error_mm, std::abs(*view.depth_mm.Pixel(u, v) - nearest * d.z()));
      }
    }
  }
  return r;
}

// Float rounding in the shader only: a pixel centre within ~1e-4 px of a silhouette may flip.
constexpr int kMaxRayCastMismatches = 2;
constexpr double kDepthTolMm = 0.01;

TEST_F(SphereImpostorGl, MaskAndDepthAreTheRayCastOfEveryPixelCentre) {
  for (bool distorted : {false, true}) {
    SCOPED_TRACE(distorted ? "distorted" : "pinhole");
    Renderer renderer;
    const RayCastComparison r = CompareWithRayCast(renderer, MakeCamera(distorted));
    EXPECT_GT(r.sphere_pixels, 1000);
    EXPECT_LE(r.label_mismatch, kMaxRayCastMismatches);
    EXPECT_LT(r.max_depth_error_mm, kDepthTolMm);
    std::cout << (distorted ? "distorted" : "pinhole") << ": " << r.sphere_pixels << " sphere pixels, "
              << r.label_mismatch << " labels differ from the CPU ray cast, depth max error " << r.max_depth_error_mm
              << " mm\n";
  }
}

// RGB under 4x MSAA against icospheres of level 5 (20480 triangles, facets < 0.001 mm deep):
// the same silhouettes up to the facets, Phong per pixel vs per vertex of a fine mesh.
constexpr double kMeanRgbTolLevels = 1.0;
constexpr double kFarPixelFraction = 0.02;  // pixels more than 8 levels off, of the sphere pixels
constexpr int kMaxMaskDiffPixels = 4;       // rim pixels whose centre lies within a facet's sagitta

TEST_F(SphereImpostorGl, MsaaRgbMatchesFinelyTessellatedSpheres) {
  RendererOptions options;
  options.msaa_samples = 4;
  Renderer renderer(options);
  for (bool distorted : {false, true}) {
    SCOPED_TRACE(distorted ? "distorted" : "pinhole");
    const CameraIntrinsics camera = MakeCamera(distorted);
    const Mesh exact = Scene();
    const RenderedView a = renderer.Render(exact, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
    const RenderedView b = renderer.Render(TessellateSpheres(exact, 5), camera, Eigen::Isometry3d::Identity(),
                                           Lighting(), Background());
    int mask_diff = 0, sphere_pixels = 0, far = 0;
    double sum = 0.0;
    for (size_t i = 0; i < a.mask.data.size(); ++i) {
      mask_diff += a.mask.data[i] != b.mask.data[i] ? 1 : 0;
      if (a.mask.data[i] < kLabelFirstMarker && b.mask.data[i] < kLabelFirstMarker) continue;
      ++sphere_pixels;
      int worst = 0;
      for (int k = 0; k < 3; ++k) {
        const int d = std::abs(int(a.rgb.data[3 * i + k]) - int(b.rgb.data[3 * i + k]));
        sum += d / 3.0;
        worst = std::max(worst, d);
      }
      far += worst > 8 ? 1 : 0;
    }
    ASSERT_GT(sphere_pixels, 1000);
    EXPECT_LE(mask_diff, kMaxMaskDiffPixels);
    EXPECT_LT(sum / sphere_pixels, kMeanRgbTolLevels);
    EXPECT_LT(far, kFarPixelFraction * sphere_pixels);
    std::cout << (distorted ? "distorted" : "pinhole") << ": " << sphere_pixels << " sphere pixels, mask differs at "
              << mask_diff << ", RGB mean " << sum / sphere_pixels << " levels, " << far << " pixels > 8 levels\n";
  }
}

TEST_F(SphereImpostorGl, TrianglesOptionRendersTheReferenceIcospheres) {
  RendererOptions options;
  options.msaa_samples = 4;
  options.spheres_as_triangles = true;
  Renderer reference(options);
  options.spheres_as_triangles = false;
  Renderer plain(options);
  const CameraIntrinsics camera = MakeCamera(true);
  const Mesh exact = Scene();
  const RenderedView a = reference.Render(exact, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  const RenderedView b = plain.Render(TessellateSpheres(exact, kSphereTriangleSubdivisions), camera,
                                      Eigen::Isometry3d::Identity(), Lighting(), Background());
  EXPECT_EQ(a.rgb.data, b.rgb.data);
  EXPECT_EQ(a.mask.data, b.mask.data);
  EXPECT_EQ(a.depth_mm.data, b.depth_mm.data);
  // ... and the impostors are not the icospheres.
  EXPECT_NE(plain.Render(exact, camera, Eigen::Isometry3d::Identity(), Lighting(), Background()).mask.data, a.mask.data);
}

// The RGB-only MSAA pass finds its box from the vertices and the spheres' quads (no label pass):
// it must contain every sphere sample, so the image equals the whole-view pass's.
TEST_F(SphereImpostorGl, BoxedMsaaWithoutLabelPassCoversTheSpheres) {
  RendererOptions boxed_options;
  boxed_options.msaa_samples = 4;
  RendererOptions whole_options = boxed_options;
  whole_options.msaa_whole_view = true;
  Renderer boxed(boxed_options);
  Renderer whole(whole_options);
  Mesh spheres;  // no triangles: the box comes from the quads alone
  spheres.spheres = Scene().spheres;
  const RenderOutputs rgb_only{true, false, false};
  for (bool distorted : {false, true}) {
    const CameraIntrinsics camera = MakeCamera(distorted);
    const RenderedView a =
        boxed.Render(spheres, camera, Eigen::Isometry3d::Identity(), Lighting(), Background(), rgb_only);
    const RenderedView b =
        whole.Render(spheres, camera, Eigen::Isometry3d::Identity(), Lighting(), Background(), rgb_only);
    EXPECT_EQ(a.rgb.data, b.rgb.data) << (distorted ? "distorted" : "pinhole");
  }
}

// An impostor cannot be clipped: a render with a sphere that reaches the near plane draws its
// spheres as icospheres, which the near plane clips like any triangle.
TEST_F(SphereImpostorGl, SphereReachingTheNearPlaneIsDrawnClippedAsTriangles) {
  RendererOptions options;
  options.near_mm = 10.0;
  Renderer renderer(options);
  Mesh mesh;
  mesh.spheres.push_back({Eigen::Vector3f(0, 0, 14), 5.0f, {255, 0, 0}, kLabelFirstMarker});  // reaches z = 9
  mesh.spheres.push_back({Eigen::Vector3f(20, 0, 400), 5.0f, {0, 255, 0}, kLabelFirstMarker + 1});
  const CameraIntrinsics camera = MakeCamera(false);
  const RenderedView view = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  const RenderedView triangles = renderer.Render(TessellateSpheres(mesh, kSphereTriangleSubdivisions), camera,
                                                 Eigen::Isometry3d::Identity(), Lighting(), Background());
  EXPECT_EQ(view.mask.data, triangles.mask.data);
  EXPECT_EQ(view.rgb.data, triangles.rgb.data);
  int near_sphere = 0;
  for (uint8_t label : view.mask.data) near_sphere += label == kLabelFirstMarker ? 1 : 0;
  EXPECT_GT(near_sphere, 1000);  // cut open by the near plane, it fills much of the view
}

TEST_F(SphereImpostorGl, BadSphereThrowsNamingIt) {
  Renderer renderer;
  for (const MeshSphere& bad : {MeshSphere{Eigen::Vector3f(0, std::nanf(""), 400), 5.0f, {}, kLabelFirstMarker},
                                MeshSphere{Eigen::Vector3f(0, 0, 400), 0.0f, {}, kLabelFirstMarker},
                                MeshSphere{Eigen::Vector3f(0, 0, 400), std::nanf(""), {}, kLabelFirstMarker}}) {
    Mesh mesh = Scene();
    mesh.spheres.push_back(bad);
    try {
      renderer.Render(mesh, MakeCamera(false), Eigen::Isometry3d::Identity(), Lighting(), Background());
      FAIL() << "expected std::invalid_argument";
    } catch (const std::invalid_argument& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr("sphere 5"));
    }
  }
}

}  // namespace
}  // namespace handfit
