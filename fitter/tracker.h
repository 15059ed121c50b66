#pragma once
// Tracking over frames (beyond the paper, whose title names it but whose fits are per frame): each
// frame is fitted by `refined` under a Gaussian prior, the previous frames' estimate (FitOptions::
// pose_prior). The state is an information filter in the 20 reduced parameters: after each fit the
// marker Jacobian adds J^T J / sigma^2 to the prior's information (an iterated EKF update, as the
// MAP is a Gauss-Newton solve); between frames a random walk or a constant velocity (MotionModel)
// moves the estimate and grows its covariance.
// When the markers contradict the prediction (PosePrior::gate_chi2) the frame's plain fit restarts
// the track. docs/fitter.md, "Tracking", has the method and its limits.

#include <optional>
#include <string>

#include <Eigen/Core>

#include "fitter/fitter.h"

namespace handfit {

// How the pose moves between frames:
//   kRandomWalk: the pose's change per frame is Gaussian, sd MotionNoise per parameter;
//   kConstantVelocity: the state holds a velocity too (per frame; the rotation's in body axes), the
//     pose moves by it, and the velocity's change per frame is Gaussian, sd `acceleration` (a
//     discrete white-noise acceleration model);
//   kConstantVelocityWrist: the wrist's six parameters so, the fingers on the random walk.
enum class MotionModel { kRandomWalk, kConstantVelocity, kConstantVelocityWrist };
// "random-walk", "constant-velocity", "constant-velocity-wrist"
std::string MotionModelName(MotionModel model);
MotionModel MotionModelFromName(const std::string& name);  // throws std::invalid_argument naming it

// One standard deviation per frame (random walk: of the pose's change; constant velocity: of the
// velocity's change) for the wrist translation, the wrist rotation about each body axis, and each
// finger parameter.
struct MotionNoise {
  double translation_mm = 5.0;
  double rotation_deg = 3.0;
  double finger_deg = 5.0;
};

struct TrackerOptions {
  FitOptions fit;                // method refined, no finger or pose prior (the tracker sets the latter)
  double marker_noise_mm = 1.0;  // per-axis sigma of the measured markers, input units
  MotionModel model = MotionModel::kRandomWalk;
  MotionNoise motion;                      // the parameters on a random walk
  MotionNoise acceleration{0.5, 0.3, 0.5};  // those with a velocity
  double gate_chi2 = 45.3;                 // PosePrior::gate_chi2
  void Check() const;                      // throws std::invalid_argument naming the value
};

class HandTracker {
 public:
  // `fitter` must outlive the tracker. Throws std::invalid_argument for bad options.
  HandTracker(const HandFitter& fitter, const TrackerOptions& options);

  // Fits the next frame. The first frame after construction or Reset(), after a failed fit and
  // after a rejected prior is fitted without a prior (FitResult::pose_prior_used false or
  // pose_prior_rejected true) and starts the track again.
  FitResult Track(const MarkerSet& markers);
  void Reset();
  bool tracking() const { return estimate_.has_value(); }

 private:
  using Vector = Eigen::Matrix<double, kNumReduced, 1>;
  using Matrix = Eigen::Matrix<double, kNumReduced, kNumReduced>;
  struct Prediction {
    HandPose pose;
    Matrix covariance;   // of the pose
    Matrix information;  // its inverse: the prior's
  };
  Vector Moving() const;
  Matrix MarkerInformation(const FitResult& fit) const;
  Prediction Predict() const;
  // `prediction`: the frame's prior, or null when the frame restarts the track.
  void Update(const FitResult& fit, const Prediction* prediction);

  const HandFitter* fitter_;
  TrackerOptions options_;
  std::optional<HandPose> estimate_;
  // The state's covariance in blocks: pose (translation mm, body-frame rotation rad, fingers rad),
  // velocity (the same per frame; kConstantVelocity only) and their cross term.
  Vector velocity_ = Vector::Zero();
  Matrix pose_cov_ = Matrix::Zero(), velocity_cov_ = Matrix::Zero(), cross_cov_ = Matrix::Zero();  // cross: v x pose
};

}  // namespace handfit
