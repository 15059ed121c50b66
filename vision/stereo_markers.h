#pragma once
// From a stereo pair to the seven 3-D markers (docs/vision.md): detect in both views, pick per
// colour the left/right candidate pair that agrees best (epipolar distance, blob size and
// shape), triangulate it, and report each marker as measured or missing with the reason.
// A marker is never guessed: when no consistent pair exists it is missing.
//
// Output frame: camera 1 (the left camera), millimetres.

#include <array>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/image.h"
#include "core/json_io.h"
#include "core/marker_set.h"
#include "vision/marker_detection.h"
#include "vision/triangulation.h"

namespace handfit {

struct StereoMatchOptions {
  // A pair is consistent when its symmetric epipolar distance (undistorted px) is below this.
  double max_epipolar_distance_px = 2.0;
  // ... and its refined reprojection error (max over the views, px) is below this.
  double max_reprojection_error_px = 2.0;
  // ... and the blob radii agree once the depth difference of the two cameras is taken into
  // account: |log(ratio)| below this.
  double max_log_radius_ratio = 0.5;
  // Physical marker radius, mm, used to score the blob size against the triangulated depth
  // (0 disables the size check; set it for one's own markers).
  double marker_radius_mm = 5.0;
  // With marker_radius_mm > 0: the blob radius may differ from f * R / z by this log factor
  // (generous: partly hidden markers look smaller).
  double max_log_size_error = 0.9;
  // Triangulated points must lie between these depths in camera 1, mm.
  double min_depth_mm = 10.0;
  double max_depth_mm = 1e5;
  // All seven markers belong to one hand: a marker farther than this from the median of the
  // measured markers takes its next consistent pair, or is reported inconsistent (0 disables;
  // needs at least 3 measured markers).
  double max_hand_extent_mm = 250.0;
  TriangulationOptions triangulation;
  void Check() const;  // throws std::invalid_argument
};

enum class MarkerStatus {
  kOk,
  kMissingLeft,    // no candidate of this colour in the left view
  kMissingRight,   // ... in the right view
  kMissingBoth,
  kInconsistent,   // candidates in both views, but no pair passes the epipolar/shape/depth tests
};
std::string MarkerStatusName(MarkerStatus status);  // "ok", "missing_left", ...

struct MarkerDiagnostics {
  MarkerStatus status = MarkerStatus::kMissingBoth;
  std::string message;
  std::optional<Eigen::Vector2d> left_px, right_px;  // chosen candidates
  double epipolar_distance_px = 0.0;
  double reprojection_error_px = 0.0;  // max over the two views
  double depth_mm = 0.0;               // z in camera 1
  double confidence = 0.0;             // product of the two blob confidences, 0 when missing
  double left_radius_px = 0.0, right_radius_px = 0.0;
  int left_area_px = 0, right_area_px = 0;
  int left_candidates = 0, right_candidates = 0;
  int pairs_tested = 0;
  std::vector<std::string> rejected;  // why candidates and pairs were rejected (capped)
};

struct StereoMarkers {
  MarkerSet markers_in_cam1;
  // Markers detected in one view only (missing_left / missing_right): the camera-1 ray through
  // that view's best candidate (its area or circle centre; no sphere refit, the depth is unknown).
  std::array<std::optional<MarkerRay>, kNumMarkers> rays_in_cam1;
  std::array<MarkerDiagnostics, kNumMarkers> diagnostics;
  ViewDetections left;
  ViewDetections right;

  MarkerObservations Observations() const;  // the points and the one-view rays (FitWithRays' input)
};

// Pairs and triangulates given per-view detections (the detection step may come from anywhere).
StereoMarkers MatchAndTriangulate(const ViewDetections& left,
                                  const ViewDetections& right,
                                  const StereoCalibration& calibration,
                                  const StereoMatchOptions& options = StereoMatchOptions());

// Detects and triangulates. Throws std::invalid_argument for image sizes that differ from each
// other or from the calibration (CheckImageSizesMatch) and for bad options.
StereoMarkers DetectStereoMarkers(const ImageRgb8& left,
                                  const ImageRgb8& right,
                                  const StereoCalibration& calibration,
                                  const MarkerDetector& detector,
                                  const StereoMatchOptions& options = StereoMatchOptions());

// The fitter's marker JSON with the one-view rays (MarkerObservationsToJson, core/marker_set.h) in
// the camera-1 frame, plus "frame": "camera1", "diagnostics": {"wrist": {...}, ...}
Json StereoMarkersToJson(const StereoMarkers& result);

}  // namespace handfit
