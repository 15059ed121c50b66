#include "core/camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/matchers.h"

namespace handfit {
namespace {

TEST(ProjectToPixel, PrincipalPointAndBehindCamera) {
  CameraIntrinsics cam;
  EXPECT_THAT(*ProjectToPixel(cam, {0, 0, 500}), EigenNear(Eigen::Vector2d(319.5, 239.5), 1e-12));
  EXPECT_FALSE(ProjectToPixel(cam, {0, 0, -1}).has_value());
  EXPECT_FALSE(ProjectToPixel(cam, {0, 0, 0}).has_value());
}

TEST(UndistortNormalized, InvertsDistortion) {
  CameraIntrinsics cam;
  cam.distortion = {-0.2, 0.05, 0.001, -0.0005, 0.0};
  for (double x = -0.5; x <= 0.5; x += 0.1) {
    for (double y = -0.4; y <= 0.4; y += 0.1) {
      const Eigen::Vector2d xy(x, y);
      ASSERT_THAT(UndistortNormalized(cam, DistortNormalized(cam, xy)), EigenNear(xy, 1e-10));
    }
  }
}

TEST(StereoCalibrationCheck, RejectsDegenerateCalibrations) {
  StereoCalibration good;
  EXPECT_NO_THROW(good.Check());
  StereoCalibration zero_baseline = good;
  zero_baseline.T.setZero();
  EXPECT_THROW(zero_baseline.Check(), std::invalid_argument);
  StereoCalibration skew = good;
  skew.R(0, 1) = 0.1;
  EXPECT_THROW(skew.Check(), std::invalid_argument);
  StereoCalibration no_focal = good;
  no_focal.camera2.fx_px = 0;
  EXPECT_THROW(no_focal.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
