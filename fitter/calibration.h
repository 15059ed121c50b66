#pragma once
// Subject calibration (beyond the paper, whose §5 names hand size as its main open problem): one
// subject's hand shape (hand/hand_shape.h) estimated from a sequence of marker frames, such as a
// range of motion (hand/range_of_motion.h), as one joint least-squares problem over the shape and
// every frame's pose. docs/hands.md, "Subject calibration", has the method and its measured accuracy.
//
//   minimise  sum_k sum_m |site_m(shape, pose_k) - marker_km|^2 / sigma^2  +  |L (theta - mu)|^2
//
// over the 20 reduced parameters of every frame and the 45 calibrated dimensions theta of the
// shape: the 15 phalanges, the 15 CMC coordinates, the 9 free MP coordinates (the wrist frame's
// zeros stay zero), the thumb's base yaw, site a's y and z and site b. The prior N(mu, Sigma),
// L^T L = Sigma^-1, is the sampled population's (hand/hand_shape_sampler.h SampledShapePopulation)
// with a floor on its diagonal: it keeps dimensions the sequence does not constrain (a finger that
// never bends) near their population values given the constrained ones. The palm's outer size,
// which no marker sees, is set to its conditional mean given the calibrated dimensions; the tip
// marker offset stays the marker's. Ceres, Levenberg-Marquardt with non-monotonic steps and the
// frames eliminated (Schur complement), the Jacobians of fitter/calibration_costs.h, stopped by
// an absolute tolerance on the cost besides Ceres' relative ones (docs/hands.md, "Solver"). Initial
// poses: `refined` fits of each frame with the default shape at the median hand scale fitted to
// about 25 frames spread over the sequence (FitOptions::auto_hand_scale).
//
// The posterior standard deviation of each calibrated dimension (from the Gauss-Newton Hessian at
// the solution, the poses marginalised out, for markers of sd sigma per axis) says what the sequence
// constrained: a dimension is "constrained" when its sd is under half its prior sd.
//
// Left hands: the frames are mirrored (hand/handedness.h) and the right hand's shape is calibrated;
// a shape has no side.

#include <optional>
#include <string>
#include <vector>

#include "core/marker_set.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"
#include "hand/hand_shape.h"

namespace handfit {

struct CalibrationOptions {
  Side side = Side::kRight;
  // Per-axis sd of the markers, mm (> 0): weighs them against the prior and scales the reported sds.
  double marker_noise_mm = 1.0;
  int min_frames = 20;  // usable frames (wrist, palm and middle markers present), >= 5
  // The first flat_frames input frames are the hand held flat (hand/range_of_motion.h): their
  // flexion angles (MP and PIP of II-V, the thumb's MP and IP) get the prior N(0, flat_prior_sd_deg),
  // which tells the calibration the reach of each straight finger. 0: no such frames.
  int flat_frames = 0;
  double flat_prior_sd_deg = 2.0;  // (0, 30]
  // Robust weights: in the end each marker weighs 1 / (1 + (r / outlier_sd)^2), r its residual
  // (3-D distance) in marker sds (Cauchy's loss, after a first solve with Huber's): a marker
  // detected on the wrong blob, tens of sds off, counts for almost nothing, one at outlier_sd for
  // half, a Gaussian marker's typical 1.7 sd for 0.84. Rendered ranges of motion have such markers
  // where the thumb crosses the palm (docs/hands.md, "Robust weights"). 0: plain least squares.
  // [0, 100]
  double outlier_sd = 4.0;
  // At least one finger must flex over at least this range (its MP or PIP angle, deg) in the
  // initial fits, or the sequence cannot calibrate the fingers: refused.
  double min_flexion_range_deg = 30.0;
  // A safety net: the solver stops at its tolerances well before it on the range-of-motion
  // sequences measured (docs/hands.md, "Solver"); a result that stops here is not converged
  // (CalibrationResult::stopped_at_iteration_limit).
  int max_iterations = 1000;
  int num_threads = 1;  // Ceres' residual evaluation; the result does not depend on it
  // Start from this shape (a previous calibration) instead of the default hand at the frames'
  // fitted scale; the initial poses are then fitted with it.
  std::optional<HandShape> initial_shape;
  void Check() const;  // throws std::invalid_argument naming the value
};

struct CalibratedDimension {
  int index = -1;      // into ShapeVector (hand/hand_shape.h)
  std::string name;    // ShapeDimNames()[index]
  double value = 0.0;  // calibrated (mm or deg)
  double prior_mean = 0.0;
  double prior_sd = 0.0;
  double sd = 0.0;           // posterior
  bool constrained = false;  // sd < prior_sd / 2
};

struct CalibrationResult {
  HandShape shape;
  std::vector<CalibratedDimension> dimensions;  // the 45 calibrated ones, in ShapeVector order
  std::vector<HandPose> poses;                  // one per input frame (zero for unusable frames)
  std::vector<bool> frame_used;
  int frames_used = 0;
  double initial_hand_scale = 1.0;    // median of the initial fits' hand scales
  double rms_marker_residual_mm = 0;  // over every used marker coordinate, at the solution
  int iterations = 0;                 // the solver's steps, accepted or not
  bool converged = false;             // the solver stopped at its tolerances
  bool stopped_at_iteration_limit = false;  // not converged: the shape is the last iterate
  std::string solver_message;               // why the solver stopped (Ceres' summary)
  double time_s = 0;
  std::vector<std::string> notes;  // fingers whose dimensions the sequence left to the prior, ...
};

// Throws std::invalid_argument naming the reason when the sequence cannot calibrate: fewer than
// min_frames usable frames (saying how many frames lack which marker), no finger motion, a finger
// whose tip is missing in every usable frame is only noted. Never returns a NaN.
CalibrationResult CalibrateHandShape(const std::vector<MarkerSet>& frames, const CalibrationOptions& options);

// The indices (into ShapeVector) of the calibrated dimensions, in order.
const std::vector<int>& CalibratedShapeDims();

// The marker sites of a right hand of shape `shape` at reduced pose `pose` (world_from_wrist from the
// pose's wrist), through fitter/shape_kinematics.h: what the calibration fits. For tests.
std::array<Eigen::Vector3d, kNumMarkers> ShapeMarkerSites(const HandShape& shape, const ReducedPose& pose);

}  // namespace handfit
