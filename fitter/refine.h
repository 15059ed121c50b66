#pragma once
// Nonlinear least squares on the seven marker residuals over the 20 reduced parameters
// (hand/hand_pose.h ReducedPose): the `refined` method (our Levenberg-Marquardt with the
// analytic Jacobian, box constraints by projection, wrist rotation updated on the manifold)
// and the `generic` baseline (Ceres LM over the same 20 parameters, Euler angles, bounds).
// Residual i (3 rows) = model marker site i - measured marker i, world frame, mm; missing
// markers contribute zero rows.

#include <array>
#include <functional>

#include <Eigen/Core>

#include "hand/hand_model.h"
#include "hand/hand_pose.h"
#include "core/palette.h"

namespace handfit {

inline constexpr int kNumResiduals = 3 * kNumMarkers;
using MarkerJacobianMatrix = Eigen::Matrix<double, kNumResiduals, kNumReduced>;

// How the three wrist rotation columns are defined:
//   kEuler: d/d(phi_x, phi_y, phi_z) of R = Rx Ry Rz (the ReducedPose parameters themselves);
//   kLocal: d/d(delta) of R * exp([delta]x) at delta = 0 (body-frame increments; no gimbal lock).
enum class RotationParam { kEuler, kLocal };

// Marker sites (world, mm) of the constrained pose `reduced` and d(sites)/d(reduced), with
// the constraints (DIP = 2/3 PIP, thumb couplings) folded into the columns. Analytic.
void MarkerSitesAndJacobian(const HandModel& model, const ReducedPose& reduced, RotationParam rotation,
                            std::array<Eigen::Vector3d, kNumMarkers>* sites, MarkerJacobianMatrix* jacobian);

struct LeastSquaresFit {
  ReducedPose pose;
  int iterations = 0;
  bool converged = false;
  double final_cost = 0.0;  // 0.5 * sum of squared residuals (+ a ParameterPrior's term), mm^2
};

// 21 residuals of a pose (mm) and, when `jacobian` is not null, their derivative with
// RotationParam::kLocal wrist columns.
using MarkerResidualVector = Eigen::Matrix<double, kNumResiduals, 1>;
using MarkerResidualFunction =
    std::function<void(const ReducedPose& pose, MarkerResidualVector* residuals, MarkerJacobianMatrix* jacobian)>;

struct ParameterPrior;  // below

// Our LM from `start` on any such residuals: R <- R exp(delta) for the wrist, box constraints
// ReducedLimits(model) by projection, an active set at the bounds.
LeastSquaresFit BoundedLevenbergMarquardt(const HandModel& model, const MarkerResidualFunction& evaluate,
                                          const ReducedPose& start, int max_iterations,
                                          const ParameterPrior* prior = nullptr);

// Extra terms of RefineLeastSquares (both off by default):
//   frozen: the parameters i where frozen[i] stay at their values in `start` (their Jacobian columns
//     are zero, so the solver never moves them; the wrist's Euler angles up to round-off). The
//     noise section's oracle fits: the wrist alone given the true finger angles, and the reverse.
//   prior: a Gaussian prior on the reduced parameters (ParameterPrior), for MAP fits.
using ReducedMask = std::array<bool, kNumReduced>;
struct RefineTerms {
  ReducedMask frozen{};
  const ParameterPrior* prior = nullptr;
};

using ReducedVector = Eigen::Matrix<double, kNumReduced, 1>;
using ReducedMatrix = Eigen::Matrix<double, kNumReduced, kNumReduced>;

// A Gaussian prior added to the least squares: the cost gets 0.5 |W e(pose)|^2, in mm^2 like the
// marker term, where e = (t - t_mean, log(R_mean^T R), finger parameters - their means): translation
// in mm, the rotation as a body-frame rotation vector in rad, fingers in rad. W is the square root
// of the prior's information times the marker noise variance (W^T W = sigma_marker^2 Sigma^-1), so
// a diagonal W_ii = (marker noise sigma, mm) / (prior sigma of parameter i) is independent priors.
// The finger prior's W is diagonal on the fingers; the tracker's (fitter/tracker.h) is full.
// `pose` - `from` in the prior's error coordinates: translation and fingers subtracted, the rotation
// as the body-frame rotation vector log(R_from^T R_pose).
ReducedVector ReducedDifference(const ReducedPose& from, const ReducedPose& pose);

struct ParameterPrior {
  ReducedPose mean;
  ReducedMatrix weight = ReducedMatrix::Zero();
  ReducedVector Error(const ReducedPose& pose) const { return ReducedDifference(mean, pose); }
  double Cost(const ReducedPose& pose) const;
};

// d log(exp(phi) exp(delta)) / d delta at delta = 0: the inverse right Jacobian of SO(3), which
// maps the solver's body-frame rotation increments onto the prior's rotation error.
Eigen::Matrix3d InverseRightJacobianSo3(const Eigen::Vector3d& phi);

// BoundedLevenbergMarquardt on the measured marker positions. `present[i]` says whether marker
// i is used. final_cost includes the prior's term.
LeastSquaresFit RefineLeastSquares(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                                   const std::array<bool, kNumMarkers>& present, const ReducedPose& start,
                                   int max_iterations, const RefineTerms& terms = {});

// Ceres Levenberg-Marquardt (DENSE_QR, one thread) over the 20 reduced parameters with the
// joint limits as bounds, from `start`.
LeastSquaresFit CeresLeastSquares(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                                  const std::array<bool, kNumMarkers>& present, const ReducedPose& start,
                                  int max_iterations);

}  // namespace handfit
