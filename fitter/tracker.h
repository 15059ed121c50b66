#pragma once
// Tracking over frames (beyond the paper, whose title names it but whose fits are per frame): each
// frame is fitted by `refined` under a Gaussian prior, the previous frames' estimate (FitOptions::
// pose_prior). The state is an information filter in the 20 reduced parameters: after each fit the
// marker Jacobian adds J^T J / sigma^2 to the prior's information (an iterated EKF update, as the
// MAP is a Gauss-Newton solve); between frames a random walk adds MotionNoise^2 to the covariance.
// When the markers contradict the prediction (PosePrior::gate_chi2) the frame's plain fit restarts
// the track. docs/fitter.md, "Tracking", has the method and its limits.

#include <optional>

#include <Eigen/Core>

#include "fitter/fitter.h"

namespace handfit {

// The random walk between frames: one standard deviation of each parameter's change per frame.
struct MotionNoise {
  double translation_mm = 5.0;
  double rotation_deg = 3.0;  // about each body axis
  double finger_deg = 5.0;
};

struct TrackerOptions {
  FitOptions fit;               // method refined, no finger or pose prior (the tracker sets the latter)
  double marker_noise_mm = 1.0;  // per-axis sigma of the measured markers, input units
  MotionNoise motion;
  double gate_chi2 = 45.3;       // PosePrior::gate_chi2
  void Check() const;            // throws std::invalid_argument naming the value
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
  void Update(const FitResult& fit, const Eigen::Matrix<double, kNumReduced, kNumReduced>* prior_information);

  const HandFitter* fitter_;
  TrackerOptions options_;
  std::optional<HandPose> estimate_;
  Eigen::Matrix<double, kNumReduced, kNumReduced> covariance_;
};

}  // namespace handfit
