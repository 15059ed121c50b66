#pragma once
// Stereo calibration files: OpenCV FileStorage (YAML for .yml/.yaml, JSON for .json, XML for
// .xml), with the names cv::stereoCalibrate returns, so a user's own calibration script can
// write the file with `fs << "cameraMatrix1" << K1 << ...`:
//
//   cameraMatrix1, cameraMatrix2   3x3 K (fx, 0, cx; 0, fy, cy; 0, 0, 1), pixels
//   distCoeffs1, distCoeffs2       1x4, 1x5 (k1, k2, p1, p2[, k3]), or longer with zero extras
//   R, T                           cam2_from_cam1: x_in_cam2 = R * x_in_cam1 + T; T in mm
//                                  (calibrate with the board's square size given in mm)
//   imageSize                      [width, height] of both images, pixels
//   imageSize2 (optional)          [width, height] of camera 2 when it differs
//
// Pixel centres are at integer coordinates (OpenCV), see core/camera.h.

#include <string>

#include <Eigen/Core>

#include "core/camera.h"

namespace handfit {

// Reads and validates a calibration file. Its text is checked by a strict parser of its format
// first (vision/storage_syntax.h: at most 1 MiB, nested at most 8 levels), because OpenCV's
// readers can hang on malformed text. Throws std::runtime_error when the file cannot be
// opened or parsed, and std::invalid_argument naming the file and the field for a missing or
// malformed field (wrong matrix size, non-finite values, unsupported distortion terms) and for
// a calibration StereoCalibration::Check rejects (non-positive focal length, R not
// orthonormal, zero baseline).
StereoCalibration ReadStereoCalibration(const std::string& path);

// The same from the file's text (YAML, JSON or XML, as a file would hold it: what a dataset's
// tar member calib.yml holds). `context` names the text in the messages (a file or member name).
StereoCalibration ParseStereoCalibration(const std::string& text, const std::string& context);

// Writes `calibration` (checked first, std::invalid_argument) in the format chosen by the
// extension (.yml/.yaml/.json/.xml; anything else throws std::invalid_argument). Throws
// std::runtime_error when the file cannot be written.
void WriteStereoCalibration(const std::string& path, const StereoCalibration& calibration);

// Throws std::invalid_argument when an image size differs from the calibration's:
// "<what>: left image is 640x480 but the calibration says 1280x960".
void CheckImageSizesMatch(const StereoCalibration& calibration,
                          const Eigen::Vector2i& left_size_px,
                          const Eigen::Vector2i& right_size_px,
                          const std::string& what = "stereo images");

// Undistorts pixel coordinates to normalised image coordinates (x/z, y/z) of `camera`
// (cv::undistortPoints semantics; the identity on K^-1 when there is no distortion).
Eigen::Vector2d PixelToNormalized(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel);

// The undistorted pixel: K * PixelToNormalized(camera, pixel), i.e. where an ideal pinhole
// camera with the same K would see the point.
Eigen::Vector2d UndistortPixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel);

}  // namespace handfit
