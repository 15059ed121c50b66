#pragma once
// Triangulation of one point seen in N >= 2 calibrated views (docs/vision.md, "Triangulation").
//
// Each view is a camera (intrinsics with OpenCV distortion, core/camera.h) and its pose
// cam_from_ref (x_in_cam = cam_from_ref * x_in_ref); observations are distorted pixels as
// detected. The pixels are undistorted to normalised coordinates first, then
//   1. linear DLT (Hartley & Zisserman, Multiple View Geometry, 2nd ed., §12.2): the SVD null
//      vector of the stacked x * P3 - P1, y * P3 - P2 rows, on normalised coordinates;
//   2. Gauss-Newton on the 3 coordinates of the point, minimising the sum of squared
//      reprojection errors in undistorted pixels (each view's residual scaled by its focal
//      lengths), which is the maximum-likelihood estimate for isotropic pixel noise.
// The reported reprojection errors are measured in the original (distorted) pixels.
//
// Expected failures are results (std::nullopt / status), never exceptions: parallel rays,
// a point behind a camera, or a refinement that does not converge.

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/camera.h"

namespace handfit {

struct CalibratedView {
  CameraIntrinsics camera;
  Eigen::Isometry3d cam_from_ref = Eigen::Isometry3d::Identity();
};

// The two views of a stereo calibration with camera 1 as the reference frame.
std::vector<CalibratedView> StereoViews(const StereoCalibration& calibration);

struct TriangulationOptions {
  int max_iterations = 20;
  // Rays closer to parallel than this (largest angle between any two rays) give nullopt.
  double min_ray_angle_rad = 1e-4;
  // The point must lie at least this far in front of every camera (z in the camera frame).
  double min_depth_mm = 1.0;
  void Check() const;  // throws std::invalid_argument
};

struct TriangulatedPoint {
  Eigen::Vector3d p_in_ref = Eigen::Vector3d::Zero();  // mm
  Eigen::Vector3d p_dlt_in_ref = Eigen::Vector3d::Zero();  // the linear estimate, mm
  std::vector<double> reprojection_error_px;  // per view, distorted pixels
  double rms_reprojection_error_px = 0.0;
  double max_reprojection_error_px = 0.0;
  double max_ray_angle_rad = 0.0;
  int iterations = 0;
};

// Triangulates one point. `pixels[i]` is the observation in `views[i]`. Throws
// std::invalid_argument when the sizes differ or fewer than two views are given (caller
// error); returns nullopt for parallel rays, a point behind a camera or non-finite results.
std::optional<TriangulatedPoint> TriangulatePoint(const std::vector<CalibratedView>& views,
                                                  const std::vector<Eigen::Vector2d>& pixels,
                                                  const TriangulationOptions& options = TriangulationOptions());

// The linear estimate alone (normalised coordinates, no refinement); nullopt when degenerate.
std::optional<Eigen::Vector3d> TriangulateDlt(const std::vector<CalibratedView>& views,
                                              const std::vector<Eigen::Vector2d>& pixels);

// Symmetric epipolar distance in undistorted pixels: the mean of the distance from the right
// point to the epipolar line of the left point (in camera 2) and vice versa.
double EpipolarDistancePx(const StereoCalibration& calibration,
                          const Eigen::Vector2d& left_px,
                          const Eigen::Vector2d& right_px);

}  // namespace handfit
