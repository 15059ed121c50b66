// DrawStereoOverlay: where it draws what, on a plain grey pair.
#include "vision/fit_overlay.h"

#include <gtest/gtest.h>

#include "core/camera.h"

namespace handfit {
namespace {

constexpr int kGrey = 100;

struct Scene {
  StereoCalibration calibration;
  ImageRgb8 left{640, 480, kGrey}, right{640, 480, kGrey};
};

// Two bones at 500 mm: a measured one (index colour) along x, a guessed one along y.
OverlaySkeleton TwoBones() {
  OverlaySkeleton s;
  s.points_in_cam1 = {Eigen::Vector3d(-40, 0, 500), Eigen::Vector3d(40, 0, 500), Eigen::Vector3d(-40, 80, 500)};
  s.bones = {{0, 1, 1, false}, {0, 2, 2, true}};
  return s;
}

int TitleBand(int lines) { return lines * 18 + 8; }

std::array<int, 3> At(const ImageRgb8& image, const Eigen::Vector2d& px, int x_offset, int band) {
  const uint8_t* p =
      image.Pixel(static_cast<int>(std::lround(px.x())) + x_offset, static_cast<int>(std::lround(px.y())) + band);
  return {p[0], p[1], p[2]};
}

TEST(DrawStereoOverlay, BothViewsSideBySideUnderTheTitle) {
  Scene s;
  OverlayInput in;
  in.left = &s.left;
  in.right = &s.right;
  in.calibration = &s.calibration;
  in.title = "ok refined";
  const ImageRgb8 out = DrawStereoOverlay(in);
  EXPECT_EQ(out.width, 1280);
  EXPECT_EQ(out.height, 480 + TitleBand(1));
}

TEST(DrawStereoOverlay, MeasuredBonesInTheirColourGuessedOnesDashedGrey) {
  Scene s;
  OverlayInput in;
  in.left = &s.left;
  in.right = &s.right;
  in.calibration = &s.calibration;
  in.fit = TwoBones();
  const ImageRgb8 out = DrawStereoOverlay(in);
  ASSERT_EQ(out.height, 480);  // no title, no band
  for (const auto& [camera, from_cam1, x_offset] :
       {std::tuple{s.calibration.camera1, Eigen::Isometry3d::Identity(), 0},
        std::tuple{s.calibration.camera2, s.calibration.Cam2FromCam1(), 640}}) {
    // Copies: clang 14 does not let a lambda capture structured bindings.
    const CameraIntrinsics cam = camera;
    const Eigen::Isometry3d cam_from_cam1 = from_cam1;
    const auto px = [&](const Eigen::Vector3d& p) { return *ProjectToPixel(cam, cam_from_cam1 * p); };
    const Eigen::Vector2d a = px(Eigen::Vector3d(-40, 0, 500)), b = px(Eigen::Vector3d(40, 0, 500));
    const Eigen::Vector2d c = px(Eigen::Vector3d(-40, 80, 500));
    // The measured bone, in the index finger's colour (RGB 60, 220, 60) at its middle.
    const std::array<int, 3> mid = At(out, 0.5 * (a + b), x_offset, 0);
    EXPECT_NEAR(mid[1], 220, 30) << x_offset;
    EXPECT_LT(mid[0], 120) << x_offset;
    // The guessed bone: grey dashes, with gaps of background between them.
    int dash = 0, gap = 0;
    for (int k = 10; k < 90; ++k) {
      const std::array<int, 3> p = At(out, a + (c - a) * (k / 100.0), x_offset, 0);
      EXPECT_EQ(p[0], p[2]) << "grey, never a finger colour, at " << k;
      if (p[0] >= 140) ++dash;
      if (p[0] == kGrey) ++gap;
    }
    EXPECT_GT(dash, 20) << x_offset;
    EXPECT_GT(gap, 10) << x_offset;
  }
}

TEST(DrawStereoOverlay, RefusesMissingInputs) {
  Scene s;
  OverlayInput in;
  in.left = &s.left;
  EXPECT_THROW(DrawStereoOverlay(in), std::invalid_argument);
  in.right = &s.right;
  EXPECT_THROW(DrawStereoOverlay(in), std::invalid_argument);  // no calibration
  ImageRgb8 small(320, 240, kGrey);
  in.calibration = &s.calibration;
  in.right = &small;
  EXPECT_THROW(DrawStereoOverlay(in), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
