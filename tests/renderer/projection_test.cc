// Pure tests of the camera -> GL mapping (no GL context needed).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/camera.h"
#include "renderer/renderer.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

constexpr double kTolPx = 1e-9;

CameraIntrinsics MakeCamera() {
  CameraIntrinsics c;
  c.width_px = 640;
  c.height_px = 480;
  c.fx_px = 610.0;
  c.fy_px = 590.0;
  c.cx_px = 317.25;
  c.cy_px = 241.75;
  return c;
}

// Window coordinates of the GL fragment centre that a camera-frame point lands in, expressed as
// OpenCV pixel coordinates: fragment (i, j) has its centre at window (i + 0.5, j + 0.5) and GL
// row j is image row j (renderer.h), so the OpenCV pixel is (x_win - 0.5, y_win - 0.5).
Eigen::Vector2d GlPixel(const CameraIntrinsics& camera, const Eigen::Vector3d& p_in_cam) {
  const Eigen::Matrix4d proj = GlProjectionFromK(camera, 10.0, 5000.0);
  const Eigen::Vector4d clip = proj * p_in_cam.homogeneous();
  const Eigen::Vector3d ndc = clip.head<3>() / clip.w();
  const double x_win = (ndc.x() + 1.0) * 0.5 * camera.width_px;
  const double y_win = (ndc.y() + 1.0) * 0.5 * camera.height_px;
  return Eigen::Vector2d(x_win - 0.5, y_win - 0.5);
}

TEST(GlProjectionFromK, MatchesOpenCvProjection) {
  const CameraIntrinsics camera = MakeCamera();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 500), Eigen::Vector3d(-80, 60, 420),
                                   Eigen::Vector3d(130, -95, 700), Eigen::Vector3d(1e-8, -1e-8, 11)}) {
    const Eigen::Vector2d expected = *ProjectToPixel(camera, p);
    EXPECT_THAT(GlPixel(camera, p), EigenNear(expected, kTolPx)) << p.transpose();
  }
}

TEST(GlProjectionFromK, PrincipalPointIsPixelCentreNotCorner) {
  // The half-pixel convention: a point on the optical axis with cx = 0, cy = 0 lands in the
  // centre of the top-left pixel, i.e. at window coordinates (0.5, 0.5) = GL fragment (0, 0).
  CameraIntrinsics camera = MakeCamera();
  camera.cx_px = 0.0;
  camera.cy_px = 0.0;
  const Eigen::Matrix4d proj = GlProjectionFromK(camera, 10.0, 5000.0);
  const Eigen::Vector4d clip = proj * Eigen::Vector4d(0, 0, 300, 1);
  EXPECT_NEAR((clip.x() / clip.w() + 1.0) * 0.5 * camera.width_px, 0.5, kTolPx);
  EXPECT_NEAR((clip.y() / clip.w() + 1.0) * 0.5 * camera.height_px, 0.5, kTolPx);
}

TEST(GlProjectionFromK, ImageTopIsLowGlRow) {
  // y down in the camera is a larger image row v, which is a larger GL row (no flip in NDC).
  const CameraIntrinsics camera = MakeCamera();
  EXPECT_LT(GlPixel(camera, Eigen::Vector3d(0, -50, 500)).y(), GlPixel(camera, Eigen::Vector3d(0, 50, 500)).y());
}

TEST(GlProjectionFromK, DepthRangeMapsNearAndFar) {
  const CameraIntrinsics camera = MakeCamera();
  const Eigen::Matrix4d proj = GlProjectionFromK(camera, 10.0, 5000.0);
  const Eigen::Vector4d near_clip = proj * Eigen::Vector4d(0, 0, 10, 1);
  const Eigen::Vector4d far_clip = proj * Eigen::Vector4d(0, 0, 5000, 1);
  EXPECT_NEAR(near_clip.z() / near_clip.w(), -1.0, 1e-12);
  EXPECT_NEAR(far_clip.z() / far_clip.w(), 1.0, 1e-12);
}

TEST(SphereImageCentroidPx, OnAxisIsPrincipalPoint) {
  const CameraIntrinsics camera = MakeCamera();
  const auto c = SphereImageCentroidPx(camera, Eigen::Vector3d(0, 0, 500), 5.0);
  ASSERT_TRUE(c.has_value());
  EXPECT_THAT(*c, EigenNear(Eigen::Vector2d(camera.cx_px, camera.cy_px), kTolPx));
}

TEST(SphereImageCentroidPx, OffAxisShiftsOutwards) {
  // The ellipse centre lies further from the principal point than the centre's projection.
  const CameraIntrinsics camera = MakeCamera();
  const Eigen::Vector3d p(150, 0, 400);
  const Eigen::Vector2d proj = *ProjectToPixel(camera, p);
  const Eigen::Vector2d cen = *SphereImageCentroidPx(camera, p, 20.0);
  const double expected_shift_px = camera.fx_px * 150.0 * (400.0 / (400.0 * 400.0 - 400.0) - 1.0 / 400.0);
  EXPECT_NEAR(cen.x() - proj.x(), expected_shift_px, 1e-9);
  EXPECT_GT(expected_shift_px, 0.0);
  EXPECT_FALSE(SphereImageCentroidPx(camera, Eigen::Vector3d(0, 0, 4), 5.0).has_value());
}

TEST(RendererOptions, CheckRejectsBadClipPlanes) {
  RendererOptions options;
  options.near_mm = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = RendererOptions();
  options.msaa_samples = -1;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

TEST(Lighting, CheckRejectsBadLights) {
  Lighting lighting;
  lighting.lights[0].direction_to_light_in_world = Eigen::Vector3d::Zero();
  EXPECT_THROW(lighting.Check(), std::invalid_argument);
  lighting = Lighting();
  lighting.lights.resize(5);
  EXPECT_THROW(lighting.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
