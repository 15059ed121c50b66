#include "vision/triangulation.h"

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/rng.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

StereoCalibration MakeStereoRig(double baseline_mm, bool distortion) {
  StereoCalibration calib;
  calib.T = Eigen::Vector3d(-baseline_mm, 0, 0);
  calib.R = Eigen::AngleAxisd(-0.1, Eigen::Vector3d::UnitY()).toRotationMatrix();
  if (distortion) {
    calib.camera1.distortion = {-0.15, 0.04, 0.0008, -0.0005, 0.0};
    calib.camera2.distortion = {-0.12, 0.02, -0.0004, 0.0006, 0.0};
  }
  return calib;
}

struct Case {
  const char* name;
  bool distortion;
};

class TriangulatePointTest : public ::testing::TestWithParam<Case> {};

TEST_P(TriangulatePointTest, RecoversProjectedPoints) {
  const StereoCalibration calib = MakeStereoRig(120, GetParam().distortion);
  const auto views = StereoViews(calib);
  Rng rng(7);
  constexpr double kTolMm = 1e-6;
  constexpr double kTolPx = 1e-6;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(UniformReal(rng, -150, 150), UniformReal(rng, -120, 120), UniformReal(rng, 300, 900));
    const std::vector<Eigen::Vector2d> pixels = {*ProjectToPixel(calib.camera1, p),
                                                 *ProjectToPixel(calib.camera2, calib.Cam2FromCam1() * p)};
    const auto result = TriangulatePoint(views, pixels);
    ASSERT_TRUE(result.has_value());
    ASSERT_THAT(result->p_in_ref, EigenNear(p, kTolMm));
    ASSERT_LT(result->max_reprojection_error_px, kTolPx);
    ASSERT_LT(EpipolarDistancePx(calib, pixels[0], pixels[1]), kTolPx);
  }
}

INSTANTIATE_TEST_SUITE_P(Rigs, TriangulatePointTest,
                         ::testing::Values(Case{"pinhole", false}, Case{"distorted", true}),
                         [](const ::testing::TestParamInfo<Case>& param_info) { return std::string(param_info.param.name); });

TEST(TriangulatePoint, RefinementBeatsDltOnNoisyPixels) {
  const StereoCalibration calib = MakeStereoRig(120, false);
  const auto views = StereoViews(calib);
  Rng rng(11);
  double cost_dlt = 0, cost_refined = 0;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(UniformReal(rng, -100, 100), UniformReal(rng, -100, 100), UniformReal(rng, 400, 700));
    std::vector<Eigen::Vector2d> pixels = {*ProjectToPixel(calib.camera1, p),
                                           *ProjectToPixel(calib.camera2, calib.Cam2FromCam1() * p)};
    for (auto& px : pixels) px += Eigen::Vector2d(StandardNormal(rng), StandardNormal(rng)) * 0.5;
    const auto result = TriangulatePoint(views, pixels);
    ASSERT_TRUE(result.has_value());
    auto reprojection_sq = [&](const Eigen::Vector3d& x) {
      return (*ProjectToPixel(calib.camera1, x) - pixels[0]).squaredNorm() +
             (*ProjectToPixel(calib.camera2, calib.Cam2FromCam1() * x) - pixels[1]).squaredNorm();
    };
    cost_dlt += reprojection_sq(result->p_dlt_in_ref);
    cost_refined += reprojection_sq(result->p_in_ref);
    ASSERT_LE(reprojection_sq(result->p_in_ref), reprojection_sq(result->p_dlt_in_ref) + 1e-9);
  }
  EXPECT_LT(cost_refined, cost_dlt);
}

TEST(TriangulatePoint, ThreeViews) {
  StereoCalibration calib = MakeStereoRig(120, true);
  std::vector<CalibratedView> views = StereoViews(calib);
  CalibratedView third;
  third.camera = calib.camera1;
  third.cam_from_ref = Eigen::Translation3d(0, -100, 20) * Eigen::AngleAxisd(0.15, Eigen::Vector3d::UnitX());
  views.push_back(third);
  const Eigen::Vector3d p(20, -30, 550);
  std::vector<Eigen::Vector2d> pixels;
  for (const auto& v : views) pixels.push_back(*ProjectToPixel(v.camera, v.cam_from_ref * p));
  const auto result = TriangulatePoint(views, pixels);
  ASSERT_TRUE(result.has_value());
  EXPECT_THAT(result->p_in_ref, EigenNear(p, 1e-6));
  EXPECT_EQ(result->reprojection_error_px.size(), 3u);
}

TEST(TriangulatePoint, ParallelRaysReturnsNullopt) {
  const StereoCalibration calib = MakeStereoRig(120, false);
  // The same pixel in two cameras with parallel axes: the point is at infinity.
  StereoCalibration parallel = calib;
  parallel.R.setIdentity();
  const std::vector<Eigen::Vector2d> pixels = {{300, 200}, {300, 200}};
  EXPECT_FALSE(TriangulatePoint(StereoViews(parallel), pixels).has_value());
}

TEST(TriangulatePoint, BehindCamerasReturnsNullopt) {
  StereoCalibration calib = MakeStereoRig(120, false);
  calib.R.setIdentity();
  // Disparity of the wrong sign: the rays meet behind the cameras.
  const std::vector<Eigen::Vector2d> pixels = {{300, 240}, {400, 240}};
  EXPECT_FALSE(TriangulatePoint(StereoViews(calib), pixels).has_value());
}

TEST(TriangulatePoint, RejectsBadCallerInput) {
  const auto views = StereoViews(MakeStereoRig(120, false));
  EXPECT_THROW(TriangulatePoint(views, {{1, 2}}), std::invalid_argument);
  EXPECT_THROW(TriangulatePoint({views[0]}, {{1, 2}}), std::invalid_argument);
  EXPECT_FALSE(TriangulatePoint(views, {{NAN, 2}, {3, 4}}).has_value());
}

TEST(EpipolarDistancePx, MeasuresVerticalOffsetOnRectifiedRig) {
  StereoCalibration calib;  // parallel axes, baseline along x: epipolar lines are rows
  EXPECT_NEAR(EpipolarDistancePx(calib, {300, 200}, {250, 203}), 3.0, 1e-9);
}

}  // namespace
}  // namespace handfit
