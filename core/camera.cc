#include "core/camera.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/image_limits.h"

namespace handfit {

Eigen::Matrix3d CameraIntrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx_px, 0, cx_px, 0, fy_px, cy_px, 0, 0, 1;
  return k;
}

bool CameraIntrinsics::HasDistortion() const {
  for (double d : distortion) {
    if (d != 0.0) return true;
  }
  return false;
}

void CameraIntrinsics::Check() const {
  HANDFIT_CHECK(width_px > 0 && height_px > 0,
                "camera image size must be positive, got " << width_px << "x" << height_px);
  CheckImageSize(width_px, height_px, "camera");
  HANDFIT_CHECK(std::isfinite(fx_px) && std::isfinite(fy_px) && fx_px > 0 && fy_px > 0,
                "camera focal lengths must be positive, got fx=" << fx_px << " fy=" << fy_px);
  HANDFIT_CHECK(std::isfinite(cx_px) && std::isfinite(cy_px),
                "camera principal point must be finite, got (" << cx_px << ", " << cy_px << ")");
  for (double d : distortion) {
    HANDFIT_CHECK(std::isfinite(d), "distortion coefficients must be finite");
  }
}

Eigen::Vector2d DistortNormalized(const CameraIntrinsics& camera, const Eigen::Vector2d& xy, double radial_r2_max) {
  const auto& [k1, k2, p1, p2, k3] = camera.distortion;
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double rc = std::min(r2, radial_r2_max);
  const double radial = 1 + rc * (k1 + rc * (k2 + rc * k3));
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Eigen::Vector2d UndistortNormalized(const CameraIntrinsics& camera, const Eigen::Vector2d& xy_distorted) {
  if (!camera.HasDistortion()) return xy_distorted;
  Eigen::Vector2d xy = xy_distorted;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector2d error = DistortNormalized(camera, xy) - xy_distorted;
    xy -= error;
    if (error.norm() < 1e-14) break;
  }
  return xy;
}

std::optional<Eigen::Vector2d> ProjectToPixel(const CameraIntrinsics& camera, const Eigen::Vector3d& p_in_cam) {
  if (!(p_in_cam.z() > 0)) return std::nullopt;
  const Eigen::Vector2d xy = DistortNormalized(camera, p_in_cam.head<2>() / p_in_cam.z());
  return Eigen::Vector2d(camera.fx_px * xy.x() + camera.cx_px, camera.fy_px * xy.y() + camera.cy_px);
}

Eigen::Isometry3d StereoCalibration::Cam2FromCam1() const {
  Eigen::Isometry3d cam2_from_cam1 = Eigen::Isometry3d::Identity();
  cam2_from_cam1.linear() = R;
  cam2_from_cam1.translation() = T;
  return cam2_from_cam1;
}

void StereoCalibration::Check() const {
  camera1.Check();
  camera2.Check();
  HANDFIT_CHECK(R.allFinite() && T.allFinite(), "stereo R and T must be finite");
  const double orthonormality = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  HANDFIT_CHECK(orthonormality < 1e-6, "stereo R is not orthonormal: |R^T R - I| = " << orthonormality);
  HANDFIT_CHECK(std::abs(R.determinant() - 1.0) < 1e-6,
                "stereo R is not a rotation: det(R) = " << R.determinant());
  HANDFIT_CHECK(T.norm() > 1e-6, "stereo baseline is zero: |T| = " << T.norm() << " mm");
  HANDFIT_CHECK(T.norm() >= kMinStereoBaselineMm,
                "stereo baseline |T| = " << T.norm() << " mm is below " << kMinStereoBaselineMm
                                         << " mm: is T in metres? (the calibration's T must be in millimetres)");
  HANDFIT_CHECK(T.norm() <= kMaxStereoBaselineMm,
                "stereo baseline |T| = " << T.norm() << " mm is over " << kMaxStereoBaselineMm / 1000
                                         << " m: is T in micrometres? (the calibration's T must be in millimetres)");
}

}  // namespace handfit
