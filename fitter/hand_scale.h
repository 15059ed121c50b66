#pragma once
// The uniform hand scale fitted with the pose (FitOptions::auto_hand_scale): the scale s and the
// 20 reduced parameters that minimise sum_m |s * site_m(pose) - marker_m|^2 over every present
// marker (docs/fitter.md, "Hand size"). A hand that is the model scaled by s gives s back exactly
// from noise-free markers; a hand of other proportions gets the least-squares compromise, which
// subject calibration (fitter/calibration.h) replaces by the hand's own shape.
//
// Variable projection: the pose is refined at the current scale (RefineLeastSquares on the markers
// divided by s), then s takes the Gauss-Newton step of the joint problem with the free pose
// parameters eliminated, halved until the refined cost decreases; until no step decreases it. The
// caller starts from |b - a| against the model's (EstimateHandScale). The cost never increases.

#include <array>
#include <optional>

#include <Eigen/Core>

#include "core/palette.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"

namespace handfit {

struct HandScaleFit {
  double scale = 1.0;  // relative to the model's own scale
  ReducedPose pose;    // in model units (translation divided by `scale`)
  double cost = 0.0;   // 0.5 * sum of squared marker residuals at the solution, mm^2
  int iterations = 0;  // outer (scale) iterations
};

// From a start scale and a pose fitted at it (model units). Never throws; the caller checks the
// scale against its limits. `present[i]` says whether marker i is used.
HandScaleFit FitHandScale(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                          const std::array<bool, kNumMarkers>& present, double start_scale,
                          const ReducedPose& start_pose, int max_solver_iterations);

}  // namespace handfit
