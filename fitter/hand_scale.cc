#include "fitter/hand_scale.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

#include "fitter/refine.h"

namespace handfit {
namespace {

// The pose refined at scale s, and its marker cost in mm^2 (0.5 sum |s site - x|^2).
struct AtScale {
  double scale = 1.0;
  ReducedPose pose;
  double cost = 0.0;
};

AtScale RefineAt(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                 const std::array<bool, kNumMarkers>& present, double s, const ReducedPose& start, int iterations) {
  std::array<Eigen::Vector3d, kNumMarkers> in_model_units;
  for (int i = 0; i < kNumMarkers; ++i) in_model_units[i] = measured[i] / s;
  const LeastSquaresFit ls = RefineLeastSquares(model, in_model_units, present, start, iterations);
  return {s, ls.pose, ls.final_cost * s * s};
}

// The Gauss-Newton step of the scale with the pose eliminated: r = s sites - x, J = [s J_pose, sites],
// ds = -(J_s^T P r) / (J_s^T P J_s), P the projection off the columns of the pose parameters that
// are free (not at a joint limit). 0 when the curvature vanishes.
double ScaleStep(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                 const std::array<bool, kNumMarkers>& present, const AtScale& at) {
  const double s = at.scale;
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  MarkerJacobianMatrix j_pose;
  MarkerSitesAndJacobian(model, at.pose, RotationParam::kLocal, &sites, &j_pose);
  MarkerResidualVector r = MarkerResidualVector::Zero(), j_s = MarkerResidualVector::Zero();
  for (int i = 0; i < kNumMarkers; ++i) {
    if (!present[i]) {
      j_pose.middleRows<3>(3 * i).setZero();
      continue;
    }
    r.segment<3>(3 * i) = s * sites[i] - measured[i];
    j_s.segment<3>(3 * i) = sites[i];
  }
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  for (int p = kRThumbCmcRot; p < kNumReduced; ++p) {
    if (at.pose[p] <= limits[p].lower + 1e-9 || at.pose[p] >= limits[p].upper - 1e-9) j_pose.col(p).setZero();
  }
  j_pose *= s;
  const ReducedMatrix normal = j_pose.transpose() * j_pose + 1e-9 * ReducedMatrix::Identity();
  const Eigen::LDLT<ReducedMatrix> solver(normal);
  const MarkerResidualVector p_js = j_s - j_pose * solver.solve(j_pose.transpose() * j_s);
  const MarkerResidualVector p_r = r - j_pose * solver.solve(j_pose.transpose() * r);
  const double curvature = j_s.dot(p_js);
  return curvature > 0 ? -j_s.dot(p_r) / curvature : 0.0;
}

}  // namespace

HandScaleFit FitHandScale(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                          const std::array<bool, kNumMarkers>& present, double start_scale,
                          const ReducedPose& start_pose, int max_solver_iterations) {
  constexpr int kMaxOuterIterations = 30;
  constexpr int kMaxHalvings = 6;
  AtScale at = RefineAt(model, measured, present, start_scale, start_pose, max_solver_iterations);
  HandScaleFit out;
  for (int it = 0; it < kMaxOuterIterations; ++it) {
    out.iterations = it + 1;
    // At most a factor of 1.5 per iteration; the step is halved until the cost decreases.
    double step = std::clamp(ScaleStep(model, measured, present, at), -at.scale / 3.0, at.scale / 2.0);
    bool accepted = false;
    for (int h = 0; h < kMaxHalvings && !accepted && std::abs(step) > 1e-10 * at.scale; ++h, step *= 0.5) {
      const AtScale trial = RefineAt(model, measured, present, at.scale + step, at.pose, max_solver_iterations);
      if (trial.cost < at.cost) {
        accepted = true;
        at = trial;
      }
    }
    if (!accepted || std::abs(step) <= 1e-10 * at.scale) break;
  }
  out.scale = at.scale;
  out.pose = at.pose;
  out.cost = at.cost;
  return out;
}

}  // namespace handfit
