#pragma once
// Camera model: OpenCV pinhole. Camera frame x right, y down, z forward (optical axis).
// Pixel (u, v): u to the right, v down; the centre of the top-left pixel is (0, 0), so a pixel
// covers [u - 0.5, u + 0.5). Lens distortion is OpenCV's (k1, k2, p1, p2, k3), applied to
// normalised coordinates before K. Lengths in mm.
//
// Stereo: camera 1 ("left") is the reference; R, T map camera-1 coordinates to camera 2:
// x_in_cam2 = R * x_in_cam1 + T (the convention of cv::stereoCalibrate).

#include <array>
#include <limits>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace handfit {

struct CameraIntrinsics {
  int width_px = 640;
  int height_px = 480;
  double fx_px = 600.0;
  double fy_px = 600.0;
  double cx_px = 319.5;
  double cy_px = 239.5;
  std::array<double, 5> distortion = {0, 0, 0, 0, 0};  // k1, k2, p1, p2, k3

  Eigen::Matrix3d K() const;
  bool HasDistortion() const;
  // Throws std::invalid_argument on a non-positive size or one beyond the memory budget
  // (core/image_limits.h), a non-positive focal length, or non-finite values.
  void Check() const;
};

// Distorts normalised image coordinates (x/z, y/z) with OpenCV's model. `radial_r2_max` clamps
// r^2 in the radial term only (the renderer's vertex shader does, where the polynomial folds).
Eigen::Vector2d DistortNormalized(const CameraIntrinsics& camera, const Eigen::Vector2d& xy,
                                  double radial_r2_max = std::numeric_limits<double>::infinity());

// Inverts DistortNormalized by fixed-point iteration (as cv::undistortPoints does).
Eigen::Vector2d UndistortNormalized(const CameraIntrinsics& camera, const Eigen::Vector2d& xy_distorted);

// Projects a point given in the camera frame to pixels; nullopt when z <= 0 (behind the camera).
std::optional<Eigen::Vector2d> ProjectToPixel(const CameraIntrinsics& camera, const Eigen::Vector3d& p_in_cam);

// A stereo baseline outside [5 mm, 100 m] is a units mistake (T in metres: 0.12 "mm").
inline constexpr double kMinStereoBaselineMm = 5.0;
inline constexpr double kMaxStereoBaselineMm = 1e5;

struct StereoCalibration {
  CameraIntrinsics camera1;
  CameraIntrinsics camera2;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam2_from_cam1 rotation
  Eigen::Vector3d T = Eigen::Vector3d(-120, 0, 0);  // cam2_from_cam1 translation, mm

  Eigen::Isometry3d Cam2FromCam1() const;
  double BaselineMm() const { return T.norm(); }
  // Throws std::invalid_argument: bad intrinsics, R not orthonormal (tolerance 1e-6) or
  // det(R) != 1, a baseline of zero or outside [kMinStereoBaselineMm, kMaxStereoBaselineMm]
  // (naming the units mistake).
  void Check() const;
};

}  // namespace handfit
