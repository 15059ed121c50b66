// Renderer tests that need an OSMesa context (skipped when none can be created). Scenes are
// built from analytic test meshes (spheres, boxes) so that centroids and depths are known exactly.

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <thread>

#include <sys/resource.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/camera.h"
#include "renderer/renderer.h"
#include "tests/matchers.h"
#include "tests/renderer/test_meshes.h"

namespace handfit {
namespace {

// A 48x24 UV sphere of radius 6 px covers ~110 pixels; the quantised centroid of such a disc
// is within ~0.05 px of the true centre, the polygon's inscribed silhouette adds < 0.01 px.
constexpr double kCentroidTolPx = 0.1;
// Against a point-sampled ray-cast mask only the tessellation remains: silhouette pixels whose
// centre lies between the inscribed polygon and the true sphere flip (one or two per sphere);
// each flip moves a ~70-pixel disc's centroid by ~0.07 px.
constexpr double kRayCastTolPx = 0.15;
constexpr int kRayCastMaxPixelDiff = 4;
// The sphere's tessellation (48 x 24) deviates from the true surface by r (1 - cos(pi/24)) at
// most: 0.04 mm for r = 5 mm; the depth interpolation adds nothing (z is affine on a triangle).
constexpr double kDepthTolMm = 0.1;

class RendererGl : public ::testing::Test {
 protected:
  void SetUp() override {
    unsetenv("DISPLAY");  // the renderer must not need a display
    if (!OsMesaAvailable()) GTEST_SKIP() << "OSMesa context creation failed: GL tests skipped";
  }
};

struct Centroid {
  Eigen::Vector2d px = Eigen::Vector2d::Zero();
  int count = 0;
};

Centroid MaskCentroid(const ImageGray8& mask, uint8_t label) {
  Centroid c;
  for (int y = 0; y < mask.height; ++y) {
    for (int x = 0; x < mask.width; ++x) {
      if (*mask.Pixel(x, y) == label) {
        c.px += Eigen::Vector2d(x, y);
        ++c.count;
      }
    }
  }
  if (c.count > 0) c.px /= c.count;
  return c;
}

// Depth of the ray through pixel centre `px` hitting the sphere, along z (pinhole camera).
double RaySphereDepthMm(const CameraIntrinsics& camera, const Eigen::Vector2d& px, const Eigen::Vector3d& center,
                        double radius) {
  const Eigen::Vector3d d((px.x() - camera.cx_px) / camera.fx_px, (px.y() - camera.cy_px) / camera.fy_px, 1.0);
  // |t d - c|^2 = r^2, smallest t; z = t.
  const double a = d.squaredNorm();
  const double b = -2.0 * d.dot(center);
  const double c = center.squaredNorm() - radius * radius;
  return (-b - std::sqrt(b * b - 4 * a * c)) / (2 * a);
}

// The mask a perfect sphere gives when each pixel centre is point-sampled: ray-cast through the
// undistorted pixel centre. Its centroid is what the rendered mask's centroid should be, up to
// the tessellation (silhouette pixels whose centre lies within the polygon's sagitta).
Centroid RayCastSphereCentroid(const CameraIntrinsics& camera, const Eigen::Vector3d& center, double radius) {
  Centroid c;
  for (int v = 0; v < camera.height_px; ++v) {
    for (int u = 0; u < camera.width_px; ++u) {
      const Eigen::Vector2d xy =
          UndistortNormalized(camera, Eigen::Vector2d((u - camera.cx_px) / camera.fx_px, (v - camera.cy_px) / camera.fy_px));
      const Eigen::Vector3d d = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
      const double along = d.dot(center);
      if (along > 0 && (center - along * d).squaredNorm() < radius * radius) {
        c.px += Eigen::Vector2d(u, v);
        ++c.count;
      }
    }
  }
  if (c.count > 0) c.px /= c.count;
  return c;
}

Mesh SpheresAndBox() {
  Mesh mesh;
  testing::AppendBox(mesh, Eigen::Vector3d(0, 0, 560), Eigen::Vector3d(60, 45, 10), kLabelHand, {200, 150, 120});
  testing::AppendSphere(mesh, Eigen::Vector3d(-40, -30, 500), 6.0, kLabelFirstMarker + 0, {255, 213, 0});
  testing::AppendSphere(mesh, Eigen::Vector3d(35, 25, 480), 5.0, kLabelFirstMarker + 3, {94, 255, 0});
  return mesh;
}

TEST_F(RendererGl, ReportsCoreProfileContext) {
  Renderer renderer;
  EXPECT_THAT(renderer.GlInfo(), ::testing::HasSubstr("OpenGL"));
}

TEST_F(RendererGl, SphereCentroidMatchesConicCentreTopLeftAndBottomRight) {
  // A sphere above-left of the principal point must appear in the top-left quadrant (y-flip),
  // centred on the conic centre to a fraction of a pixel (half-pixel convention).
  Renderer renderer;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  const Mesh mesh = SpheresAndBox();
  const RenderedView view = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  ASSERT_EQ(view.mask.width, camera.width_px);
  ASSERT_EQ(view.mask.height, camera.height_px);
  const Centroid a = MaskCentroid(view.mask, kLabelFirstMarker + 0);
  const Centroid d = MaskCentroid(view.mask, kLabelFirstMarker + 3);
  ASSERT_GT(a.count, 50);
  ASSERT_GT(d.count, 50);
  EXPECT_LT(a.px.x(), camera.cx_px);
  EXPECT_LT(a.px.y(), camera.cy_px);
  EXPECT_THAT(a.px, EigenNear(*SphereImageCentroidPx(camera, Eigen::Vector3d(-40, -30, 500), 6.0), kCentroidTolPx));
  EXPECT_THAT(a.px, EigenNear(RayCastSphereCentroid(camera, Eigen::Vector3d(-40, -30, 500), 6.0).px, kRayCastTolPx));
  EXPECT_THAT(d.px, EigenNear(*SphereImageCentroidPx(camera, Eigen::Vector3d(35, 25, 480), 5.0), kCentroidTolPx));
  EXPECT_GT(MaskCentroid(view.mask, kLabelHand).count, 1000);
}

TEST_F(RendererGl, HalfPixelShiftMovesCentroidByHalfPixel) {
  // Moving cx by 0.5 px moves the rendered sphere by 0.5 px: the render follows K at sub-pixel level.
  Renderer renderer;
  CameraIntrinsics camera = testing::SmallTestCamera();
  Mesh mesh;
  testing::AppendSphere(mesh, Eigen::Vector3d(0, 0, 400), 8.0, kLabelFirstMarker, {255, 0, 0});
  const Centroid c0 = MaskCentroid(
      renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background()).mask, kLabelFirstMarker);
  camera.cx_px += 0.5;
  camera.cy_px -= 0.5;
  const Centroid c1 = MaskCentroid(
      renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background()).mask, kLabelFirstMarker);
  EXPECT_THAT(Eigen::Vector2d(c1.px - c0.px), EigenNear(Eigen::Vector2d(0.5, -0.5), kCentroidTolPx));
}

TEST_F(RendererGl, DepthIsFrontSurfaceAlongZ) {
  Renderer renderer;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  const Eigen::Vector3d center(35, 25, 480);
  const Mesh mesh = SpheresAndBox();
  const RenderedView view = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  const Eigen::Vector2d px = *ProjectToPixel(camera, center);
  const int u = static_cast<int>(std::lround(px.x()));
  const int v = static_cast<int>(std::lround(px.y()));
  EXPECT_EQ(*view.mask.Pixel(u, v), kLabelFirstMarker + 3);
  EXPECT_NEAR(*view.depth_mm.Pixel(u, v), RaySphereDepthMm(camera, Eigen::Vector2d(u, v), center, 5.0), kDepthTolMm);
  // The box's front face is at z = 550 everywhere it is seen.
  EXPECT_NEAR(*view.depth_mm.Pixel(static_cast<int>(camera.cx_px) + 30, static_cast<int>(camera.cy_px)), 550.0,
              kDepthTolMm);
  EXPECT_EQ(*view.depth_mm.Pixel(0, 0), 0.0f);
  EXPECT_EQ(*view.mask.Pixel(0, 0), kLabelBackground);
}

TEST_F(RendererGl, SameInputSameBytes) {
  Renderer renderer;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  const Mesh mesh = SpheresAndBox();
  const RenderedView a = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  const RenderedView b = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  Renderer other;
  const RenderedView c = other.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  EXPECT_EQ(a.rgb.data, b.rgb.data);
  EXPECT_EQ(a.mask.data, b.mask.data);
  EXPECT_EQ(a.depth_mm.data, b.depth_mm.data);
  EXPECT_EQ(a.rgb.data, c.rgb.data);
}

TEST_F(RendererGl, RenderIntoReusesTheViewAndMatchesRender) {
  Renderer renderer;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  const Mesh mesh = SpheresAndBox();
  Eigen::Isometry3d moved = Eigen::Isometry3d::Identity();
  moved.translation() = Eigen::Vector3d(-15, 4, 0);
  const RenderedView expected = renderer.Render(mesh, camera, moved, Lighting(), Background());
  RenderedView view = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  const uint8_t* rgb_storage = view.rgb.data.data();
  renderer.RenderInto(mesh, camera, moved, Lighting(), Background(), view);
  EXPECT_EQ(view.rgb.data.data(), rgb_storage);  // same size: storage reused
  EXPECT_EQ(view.rgb.data, expected.rgb.data);
  EXPECT_EQ(view.mask.data, expected.mask.data);
  EXPECT_EQ(view.depth_mm.data, expected.depth_mm.data);
  // A smaller camera reshapes the images; outputs not asked for come back empty.
  CameraIntrinsics small = camera;
  small.width_px = 160;
  small.height_px = 120;
  renderer.RenderInto(mesh, small, moved, Lighting(), Background(), view, RenderOutputs{true, false, false});
  EXPECT_EQ(view.rgb.width, 160);
  EXPECT_EQ(view.rgb.data.size(), 160u * 120u * 3u);
  EXPECT_TRUE(view.mask.data.empty());
  EXPECT_TRUE(view.depth_mm.data.empty());
}

TEST_F(RendererGl, MultisamplingSmoothsRgbButKeepsMaskAndDepth) {
  RendererOptions msaa;
  msaa.msaa_samples = 4;
  Renderer plain;
  Renderer smooth(msaa);
  const CameraIntrinsics camera = testing::SmallTestCamera();
  const Mesh mesh = SpheresAndBox();
  const RenderedView a = plain.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  const RenderedView b = smooth.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  EXPECT_EQ(a.mask.data, b.mask.data);
  EXPECT_EQ(a.depth_mm.data, b.depth_mm.data);
  EXPECT_NE(a.rgb.data, b.rgb.data);
}

// Boxed MSAA (the default: the multisampled pass only over the mesh pixels' bounding box,
// dilated by kMsaaBoxMarginPx) against the whole-view MSAA pass (RendererOptions::
// msaa_whole_view): mask and depth identical; RGB identical outside the dilated box (no mesh
// sample reaches there, both show the background) and within kBoxedMsaaTolLevels inside it (the
// same multisampled draw; the background drawn under MSAA vs the cached single-sample one).
constexpr int kBoxedMsaaTolLevels = 1;

struct BoxedVsWholeView {
  int max_inside = 0;   // max |RGB difference| inside the dilated box, levels
  int max_outside = 0;  // the same outside it
  bool mask_equal = false;
  bool depth_equal = false;
};

BoxedVsWholeView CompareBoxedWithWholeView(const RenderedView& boxed, const RenderedView& whole) {
  BoxedVsWholeView r;
  r.mask_equal = boxed.mask.data == whole.mask.data;
  r.depth_equal = boxed.depth_mm.data == whole.depth_mm.data;
  const int w = whole.mask.width;
  const int h = whole.mask.height;
  int x0 = w, y0 = h, x1 = -1, y1 = -1;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (*whole.mask.Pixel(x, y) != 0) {
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
        y0 = std::min(y0, y);
        y1 = std::max(y1, y);
      }
    }
  }
  x0 -= kMsaaBoxMarginPx;
  y0 -= kMsaaBoxMarginPx;
  x1 += kMsaaBoxMarginPx;
  y1 += kMsaaBoxMarginPx;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool inside = x >= x0 && x <= x1 && y >= y0 && y <= y1;
      for (int k = 0; k < 3; ++k) {
        const int d = std::abs(int(boxed.rgb.Pixel(x, y)[k]) - int(whole.rgb.Pixel(x, y)[k]));
        (inside ? r.max_inside : r.max_outside) = std::max(inside ? r.max_inside : r.max_outside, d);
      }
    }
  }
  return r;
}

TEST_F(RendererGl, BoxedMsaaMatchesWholeViewMsaa) {
  RendererOptions boxed_options;
  boxed_options.msaa_samples = 4;
  RendererOptions whole_options = boxed_options;
  whole_options.msaa_whole_view = true;
  Renderer boxed(boxed_options);
  Renderer whole(whole_options);
  CameraIntrinsics camera = testing::SmallTestCamera();
  camera.distortion = {-0.2, 0.05, 0.001, -0.001, 0.0};
  Background gradient;
  gradient.kind = Background::Kind::kGradient;
  gradient.color_top = {20, 30, 90};
  gradient.color_bottom = {230, 200, 40};
  Background image;
  image.kind = Background::Kind::kImage;
  image.image = ImageRgb8(camera.width_px, camera.height_px);
  for (int y = 0; y < camera.height_px; ++y) {
    for (int x = 0; x < camera.width_px; ++x) {
      uint8_t* p = image.image.Pixel(x, y);
      p[0] = static_cast<uint8_t>(x);
      p[1] = static_cast<uint8_t>(3 * y);
      p[2] = static_cast<uint8_t>((x * y) % 251);
    }
  }
  Mesh at_border;  // cut by the left and top image borders
  testing::AppendBox(at_border, Eigen::Vector3d(-200, -150, 600), Eigen::Vector3d(60, 45, 10), kLabelHand,
                     {200, 150, 120});
  testing::AppendSphere(at_border, Eigen::Vector3d(-215, -170, 550), 12.0, kLabelFirstMarker + 1, {0, 120, 255});
  Mesh at_bottom_right;  // cut by the right and bottom borders
  testing::AppendSphere(at_bottom_right, Eigen::Vector3d(220, 170, 600), 60.0, kLabelFirstMarker + 2, {255, 0, 80});
  Mesh with_label_zero = SpheresAndBox();  // no box to find: the whole view either way
  testing::AppendSphere(with_label_zero, Eigen::Vector3d(0, 40, 450), 5.0, 0, {90, 90, 90});
  struct Case {
    const char* name;
    Mesh mesh;
    const Background* background;
  };
  const Background solid;
  const std::vector<Case> cases = {
      {"spheres and box, gradient", SpheresAndBox(), &gradient},
      {"spheres and box, image", SpheresAndBox(), &image},
      {"spheres and box, solid", SpheresAndBox(), &solid},
      {"at the top-left border", at_border, &gradient},
      {"at the bottom-right border", at_bottom_right, &image},
      {"empty view", Mesh(), &gradient},
      {"label-0 vertices", with_label_zero, &gradient},
      // After a small mesh, a large one and back: RenderInto must not keep the previous box.
      {"spheres and box again", SpheresAndBox(), &gradient},
  };
  // RGB only: no label pass, the box comes from the projected vertices.
  const RenderOutputs rgb_only{true, false, false};
  RenderedView boxed_view;  // reused across cases, as a render loop does
  RenderedView boxed_rgb_view;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    boxed.RenderInto(c.mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), *c.background, boxed_view);
    const RenderedView whole_view = whole.Render(c.mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), *c.background);
    const BoxedVsWholeView r = CompareBoxedWithWholeView(boxed_view, whole_view);
    EXPECT_TRUE(r.mask_equal);
    EXPECT_TRUE(r.depth_equal);
    EXPECT_LE(r.max_inside, kBoxedMsaaTolLevels);
    EXPECT_EQ(r.max_outside, 0);
    boxed.RenderInto(c.mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), *c.background, boxed_rgb_view, rgb_only);
    ASSERT_TRUE(boxed_rgb_view.mask.data.empty());
    boxed_rgb_view.mask = whole_view.mask;  // for the box in the comparison
    boxed_rgb_view.depth_mm = whole_view.depth_mm;
    const BoxedVsWholeView rgb = CompareBoxedWithWholeView(boxed_rgb_view, whole_view);
    EXPECT_LE(rgb.max_inside, kBoxedMsaaTolLevels) << "RGB only";
    EXPECT_EQ(rgb.max_outside, 0) << "RGB only";
  }
  // A mesh through the near plane (RGB only: the vertex box falls back to the whole view).
  Mesh through_near;
  testing::AppendBox(through_near, Eigen::Vector3d(40, 20, 60), Eigen::Vector3d(30, 20, 80), kLabelHand, {180, 90, 60});
  RendererOptions near_options = boxed_options;
  near_options.near_mm = 30.0;
  Renderer near_boxed(near_options);
  near_options.msaa_whole_view = true;
  Renderer near_whole(near_options);
  const RenderedView near_rgb =
      near_boxed.Render(through_near, camera, Eigen::Isometry3d::Identity(), Lighting(), gradient, rgb_only);
  const RenderedView near_reference =
      near_whole.Render(through_near, camera, Eigen::Isometry3d::Identity(), Lighting(), gradient, rgb_only);
  EXPECT_EQ(near_rgb.rgb.data, near_reference.rgb.data);
  // The border cases did reach the border (else they test nothing).
  const RenderedView border = boxed.Render(at_border, camera, Eigen::Isometry3d::Identity(), Lighting(), gradient);
  EXPECT_NE(*border.mask.Pixel(0, 0), 0);
  const RenderedView corner = boxed.Render(at_bottom_right, camera, Eigen::Isometry3d::Identity(), Lighting(), image);
  EXPECT_NE(*corner.mask.Pixel(camera.width_px - 1, camera.height_px - 1), 0);
}

TEST_F(RendererGl, GradientBackground) {
  Renderer renderer;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  Background bg;
  bg.kind = Background::Kind::kGradient;
  bg.color_top = {0, 0, 0};
  bg.color_bottom = {240, 120, 60};
  const RenderedView view = renderer.Render(Mesh(), camera, Eigen::Isometry3d::Identity(), Lighting(), bg);
  EXPECT_LE(view.rgb.Pixel(5, 0)[0], 1);
  EXPECT_GE(view.rgb.Pixel(5, camera.height_px - 1)[0], 238);
  EXPECT_NEAR(view.rgb.Pixel(5, camera.height_px / 2)[1], 60, 2);
}

TEST_F(RendererGl, DistortedRenderPutsSphereAtDistortedProjection) {
  Renderer renderer;
  CameraIntrinsics camera = testing::SmallTestCamera();
  camera.distortion = {-0.25, 0.08, 0.001, -0.0015, 0.0};
  Mesh mesh;
  const Eigen::Vector3d center(-130, -95, 450);
  testing::AppendSphere(mesh, center, 6.0, kLabelFirstMarker, {255, 0, 0});
  const RenderedView view = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  ASSERT_EQ(view.rgb.width, camera.width_px);
  const Centroid c = MaskCentroid(view.mask, kLabelFirstMarker);
  ASSERT_GT(c.count, 30);
  const Eigen::Vector2d expected = *SphereImageCentroidPx(camera, center, 6.0);
  // The distorted silhouette is point-sampled at the output pixel centres (distortion is applied
  // per vertex): its centroid matches the ray-cast mask's, and both lie near the distorted
  // conic centre (the difference is the pixel quantisation of a ~100-pixel disc).
  const Centroid ray_cast = RayCastSphereCentroid(camera, center, 6.0);
  EXPECT_NEAR(c.count, ray_cast.count, kRayCastMaxPixelDiff);
  EXPECT_THAT(c.px, EigenNear(ray_cast.px, kRayCastTolPx));
  EXPECT_THAT(c.px, EigenNear(expected, 0.25));
  // Far from the undistorted position: the distortion was applied.
  CameraIntrinsics pinhole = camera;
  pinhole.distortion = {0, 0, 0, 0, 0};
  EXPECT_GT((c.px - *ProjectToPixel(pinhole, center)).norm(), 2.0);
}

TEST_F(RendererGl, TwoRenderersInTwoThreadsMatchSequential) {
  Renderer left;
  Renderer right;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  const Mesh mesh = SpheresAndBox();
  Eigen::Isometry3d right_from_world = Eigen::Isometry3d::Identity();
  right_from_world.translation() = Eigen::Vector3d(-60, 0, 0);
  const RenderedView left_seq = left.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  const RenderedView right_seq = right.Render(mesh, camera, right_from_world, Lighting(), Background());
  RenderedView left_par;
  RenderedView right_par;
  std::thread t([&] { right_par = right.Render(mesh, camera, right_from_world, Lighting(), Background()); });
  left_par = left.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
  t.join();
  EXPECT_EQ(left_seq.rgb.data, left_par.rgb.data);
  EXPECT_EQ(right_seq.rgb.data, right_par.rgb.data);
  EXPECT_NE(left_par.rgb.data, right_par.rgb.data);
}

TEST_F(RendererGl, BadMeshThrowsNamingTheIndex) {
  Renderer renderer;
  Mesh mesh = SpheresAndBox();
  mesh.triangles[3] = Eigen::Vector3i(0, 1, 999999);
  try {
    renderer.Render(mesh, testing::SmallTestCamera(), Eigen::Isometry3d::Identity(), Lighting(), Background());
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("999999"));
  }
  mesh = SpheresAndBox();
  mesh.labels.pop_back();
  EXPECT_THROW(
      renderer.Render(mesh, testing::SmallTestCamera(), Eigen::Isometry3d::Identity(), Lighting(), Background()),
      std::invalid_argument);
}

}  // namespace
}  // namespace handfit

namespace handfit {
namespace {

TEST_F(RendererGl, ImageBackgroundFollowsContentNotAddress) {
  Renderer renderer;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  Background bg;
  bg.kind = Background::Kind::kImage;
  bg.image = ImageRgb8(camera.width_px, camera.height_px, 10);
  const RenderedView a = renderer.Render(Mesh(), camera, Eigen::Isometry3d::Identity(), Lighting(), bg);
  EXPECT_EQ(a.rgb.Pixel(7, 9)[0], 10);
  // Same buffer, new content: must not show the stale texture.
  std::fill(bg.image.data.begin(), bg.image.data.end(), uint8_t{200});
  bg.image.Pixel(3, 4)[1] = 17;
  const RenderedView b = renderer.Render(Mesh(), camera, Eigen::Isometry3d::Identity(), Lighting(), bg);
  EXPECT_EQ(b.rgb.Pixel(7, 9)[0], 200);
  EXPECT_EQ(b.rgb.Pixel(3, 4)[1], 17);  // image row 4 is output row 4 (no flip)
}


// Camera z where the ray through pixel centre (u, v) enters the box (slab method in the box
// frame); nullopt when it misses. `cam_from_box` places the box (centre at the box origin).
std::optional<double> RayBoxDepthMm(const CameraIntrinsics& camera, int u, int v, const Eigen::Isometry3d& cam_from_box,
                                    const Eigen::Vector3d& half_mm) {
  const Eigen::Vector3d d_cam((u - camera.cx_px) / camera.fx_px, (v - camera.cy_px) / camera.fy_px, 1.0);
  const Eigen::Isometry3d box_from_cam = cam_from_box.inverse();
  const Eigen::Vector3d o = box_from_cam.translation();
  const Eigen::Vector3d d = box_from_cam.linear() * d_cam;
  double t_near = -1e300, t_far = 1e300;
  for (int k = 0; k < 3; ++k) {
    const double t1 = (-half_mm[k] - o[k]) / d[k];
    const double t2 = (half_mm[k] - o[k]) / d[k];
    t_near = std::max(t_near, std::min(t1, t2));
    t_far = std::min(t_far, std::max(t1, t2));
  }
  if (t_near > t_far || t_near <= 0) return std::nullopt;
  return t_near;  // d_cam.z() = 1: the ray parameter is camera z
}

// Depth comes from the GL depth buffer (reversed mapping, converted on the CPU): on flat faces
// it must be the exact plane depth up to float rounding, at near and far distances alike.
// float32 vertex positions and transforms round at ~1e-4 mm at 1000 mm.
constexpr double kPlaneDepthTolMm = 0.01;

TEST_F(RendererGl, DepthOfTiltedBoxFacesIsExactAtEveryInteriorPixel) {
  Renderer renderer;
  const CameraIntrinsics camera = testing::SmallTestCamera();
  const Eigen::Vector3d half(70, 50, 40);
  Mesh box;
  testing::AppendBox(box, Eigen::Vector3d::Zero(), half, kLabelHand, {200, 150, 120});
  for (const double distance_mm : {300.0, 1000.0, 3000.0}) {
    Eigen::Isometry3d cam_from_box = Eigen::Isometry3d::Identity();
    cam_from_box.linear() = (Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
    cam_from_box.translation() = Eigen::Vector3d(5, -3, distance_mm);
    const RenderedView view = renderer.Render(box, camera, cam_from_box, Lighting(), Background());
    double max_error = 0;
    int checked = 0;
    for (int v = 1; v + 1 < camera.height_px; ++v) {
      for (int u = 1; u + 1 < camera.width_px; ++u) {
        // Away from the silhouette, where a pixel centre may fall on either side of an edge.
        bool interior = true;
        for (int dv = -1; dv <= 1; ++dv) {
          for (int du = -1; du <= 1; ++du) interior = interior && *view.mask.Pixel(u + du, v + dv) == kLabelHand;
        }
        if (!interior) continue;
        const std::optional<double> z = RayBoxDepthMm(camera, u, v, cam_from_box, half);
        ASSERT_TRUE(z.has_value()) << "pixel " << u << "," << v << " is hand but its ray misses the box";
        max_error = std::max(max_error, std::abs(*view.depth_mm.Pixel(u, v) - *z));
        ++checked;
      }
    }
    EXPECT_GT(checked, 100) << "at " << distance_mm << " mm";
    EXPECT_LT(max_error, kPlaneDepthTolMm) << "at " << distance_mm << " mm over " << checked << " pixels";
    EXPECT_EQ(*view.depth_mm.Pixel(0, 0), 0.0f);  // background
  }
}

// Single-sample RGB composites the gradient on the CPU (cached per size); the multisampled path
// draws it in GL. Both must give the same background bytes, also after a size change.
TEST_F(RendererGl, CompositedBackgroundMatchesDrawnBackgroundAcrossSizes) {
  RendererOptions msaa;
  msaa.msaa_samples = 4;
  Renderer plain;
  Renderer drawn(msaa);
  Background bg;
  bg.kind = Background::Kind::kGradient;
  bg.color_top = {10, 200, 30};
  bg.color_bottom = {250, 5, 120};
  const Mesh mesh = SpheresAndBox();
  CameraIntrinsics camera = testing::SmallTestCamera();
  for (const int width : {320, 160, 320}) {
    camera.width_px = width;
    camera.height_px = width * 3 / 4;
    const RenderedView a = plain.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), bg);
    const RenderedView b = drawn.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), bg);
    ASSERT_EQ(a.mask.data, b.mask.data);
    int compared = 0;
    for (int v = 1; v + 1 < camera.height_px; ++v) {
      for (int u = 1; u + 1 < camera.width_px; ++u) {
        bool background = true;  // and so are its neighbours (no multisampled edge blend)
        for (int dv = -1; dv <= 1; ++dv) {
          for (int du = -1; du <= 1; ++du) background = background && *a.mask.Pixel(u + du, v + dv) == kLabelBackground;
        }
        if (!background) continue;
        for (int k = 0; k < 3; ++k) ASSERT_EQ(a.rgb.Pixel(u, v)[k], b.rgb.Pixel(u, v)[k]) << u << "," << v << " width " << width;
        ++compared;
      }
    }
    EXPECT_GT(compared, camera.width_px * camera.height_px / 2);
    // The same renderer, fresh: identical bytes (the cache holds nothing from the other size).
    Renderer fresh;
    EXPECT_EQ(fresh.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), bg).rgb.data, a.rgb.data);
  }
}

}  // namespace
}  // namespace handfit

namespace handfit {
namespace {

long MinorPageFaults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

// A frame loop must reuse its memory: without core/malloc_tuning.h glibc shrinks the heap after
// a frame and the next one page-faults its buffers back in (~1000 faults per 640x480 frame,
// which halved the frame rate in one run out of two). Counts, not times: stable under load.
TEST_F(RendererGl, FrameLoopReusesMemoryInsteadOfFaultingItBackIn) {
  constexpr int kWarmupFrames = 5;
  constexpr int kFrames = 40;
  constexpr double kMaxFaultsPerFrame = 25.0;  // the output images alone are 600 pages
  Renderer renderer;
  CameraIntrinsics camera = testing::SmallTestCamera();
  camera.width_px = 640;
  camera.height_px = 480;
  Mesh mesh = SpheresAndBox();
  for (int i = 0; i < 8; ++i) {
    testing::AppendSphere(mesh, Eigen::Vector3d(-30 + 8 * i, 0, 520), 4.0, kLabelHand, {200, 150, 120}, 64, 32);
  }
  const auto frame = [&] {
    const RenderedView view = renderer.Render(mesh, camera, Eigen::Isometry3d::Identity(), Lighting(), Background());
    ASSERT_FALSE(view.rgb.data.empty());
  };
  for (int i = 0; i < kWarmupFrames; ++i) frame();
  const long before = MinorPageFaults();
  for (int i = 0; i < kFrames; ++i) frame();
  const double per_frame = static_cast<double>(MinorPageFaults() - before) / kFrames;
  EXPECT_LT(per_frame, kMaxFaultsPerFrame) << "mesh of " << mesh.triangles.size() << " triangles";
}

}  // namespace
}  // namespace handfit
