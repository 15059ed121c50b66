#pragma once
// Markers seen in one view only (docs/fitter.md, "Markers seen in one view"; docs/reports.md).
//
// A stereo rig triangulates a marker only when both cameras see it. A marker detected in one
// image still gives a camera ray: the marker centre lies on it. The functions here fit the hand
// to the triangulated markers plus such rays: the residual of a ray marker is the distance of
// the model's marker site to the ray (3 rows: the site minus its projection on the ray, mm),
// so a ray weighs like a 3-D marker in the two directions across it and not at all along it.
//
// The observations (MarkerRay, MarkerObservations) and their JSON form are in core/marker_set.h; the
// matcher fills them (vision/stereo_markers.h, StereoMarkers::Observations).
//
// Beyond the paper: the paper's fitter needs all seven 3-D markers.

#include <array>
#include <optional>

#include <Eigen/Core>

#include "core/marker_set.h"
#include "fitter/fitter.h"
#include "fitter/refine.h"

namespace handfit {

// Where a finger with neither a point nor a ray for its tip is left.
enum class HiddenFingerDefault {
  kInitialPose,      // the fitter's initial pose (fingers II-V flexed 30/45 deg), as HandFitter::Fit
  kNeighbourMean,    // fingers II-V: flexion and PIP of the measured neighbours (hand synergy), abd 0
  kMidRange,         // the middle of each parameter's range (the median of a uniform prior)
};

struct RayFitOptions {
  // method kRefined: exact fit on the points, then least squares on points + rays (below).
  // kExact / kPaper / kGeneric: HandFitter::Fit on the points only (rays unused).
  FitOptions fit;
  // After the solve, a ray farther than this from its fitted site (a wrong blob picked in that
  // view) is dropped and the solve repeated, mm.
  double max_ray_distance_mm = 12.0;
  // Set: then, when a triangulated marker's fitted site is farther than this from its point, a ray
  // that pulls it there (a wrong blob the fit can still bend to) is dropped: the one whose removal
  // brings every point back within this distance and halves the largest residual. mm. Unset by
  // default: per frame the dropped ray's finger falls back to `hidden_finger`, a guess; the tracker,
  // whose prior holds that finger, sets it (TrackerOptions::max_point_residual_mm).
  std::optional<double> max_point_residual_mm;
  // Wrist, palm or middle marker without a point (the fitter cannot orient the wrist): try
  // wrist starts built from the wrist marker, the palm's ray (or, hidden in both views, a
  // sphere of palm positions around the wrist marker) and the middle tip's ray, fit each with
  // the exact phases and the least squares, keep the lowest cost. false: fail as Fit does.
  bool multi_start_wrist = true;
  HiddenFingerDefault hidden_finger = HiddenFingerDefault::kInitialPose;
  void Check() const;  // throws std::invalid_argument
};

// Per-marker residual weights: point (identity), ray (projector across the ray) or unused (0).
// Target: the point, or the ray origin.
struct MarkerTargets {
  std::array<Eigen::Matrix3d, kNumMarkers> weight;
  std::array<Eigen::Vector3d, kNumMarkers> target;
};
MarkerTargets TargetsOf(const MarkerObservations& observations);

// The residual rows of the targets (mm) and, if `jacobian` is not null, their Jacobian
// (MarkerSitesAndJacobian columns, RotationParam::kLocal, times the weights).
void RayResidualsAndJacobian(const HandModel& model, const ReducedPose& pose, const MarkerTargets& targets,
                             Eigen::Matrix<double, kNumResiduals, 1>* residuals, MarkerJacobianMatrix* jacobian);

// BoundedLevenbergMarquardt (fitter/refine.h, the solver of RefineLeastSquares) on the weighted
// residuals, with `prior`'s term when given. With only points and unused markers it is
// RefineLeastSquares.
LeastSquaresFit RefineWithRays(const HandModel& model, const MarkerTargets& targets, const ReducedPose& start,
                               int max_iterations, const ParameterPrior* prior = nullptr);

// Sets `result`'s pose (the model's reduced `pose`, wrist translation x `scale`), fitted markers,
// keypoints, and per-tip distances and E (Eq. 20) against the 3-D points of `points` (input
// frame, model x `scale`). Shared by FitWithRays and refinements of its result.
void SetFittedPose(const HandModel& model, const ReducedPose& pose, double scale, const MarkerSet& points,
                   FitResult* result);

// Fits the observations (input frame = the frame of the points and rays, mm). Throws only for
// invalid options (a finger prior is refused). See RayFitOptions for what it does; without rays,
// with all of wrist, palm and middle present and kInitialPose, it returns exactly
// fitter.Fit(points, options.fit). A pose prior (options.fit.pose_prior) is applied to points and
// rays together, with Fit's two starts and gate (fitter/pose_prior.h); kept, it holds the fingers no
// marker informs in place of `hidden_finger`. The message names the markers fitted to rays, the
// starts tried and the prior's outcome. A left hand's observations are fitted as the mirrored
// right hand's (HandFitter::RightHanded).
FitResult FitWithRays(const HandFitter& fitter, const MarkerObservations& observations, const RayFitOptions& options);

// One frame's observations with the default RayFitOptions: FitWithRays when they carry usable
// one-view rays and the method fits rays (`refined` without a finger prior), else HandFitter::Fit
// on the points (bit for bit: without rays it is exactly Fit), the message then naming the rays
// left unused and why. What `handfit fit`, `handfit track` and the Python module's fit call.
FitResult FitObservations(const HandFitter& fitter, const MarkerObservations& observations, const FitOptions& options);

}  // namespace handfit
