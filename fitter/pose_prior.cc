#include "fitter/pose_prior.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

namespace handfit {

ParameterPrior ToParameterPrior(const HandModel& model, const PosePrior& prior, double s) {
  HandPose mean = prior.mean;
  for (int dof : {kWristTx, kWristTy, kWristTz}) mean[dof] /= s;
  ParameterPrior out;
  try {
    out.mean = ToReduced(model, mean, 1e-6);
  } catch (const std::invalid_argument& e) {  // a bad option: tier 1
    throw std::invalid_argument(std::string("pose prior: the mean pose: ") + e.what());
  }
  ReducedMatrix information = prior.information;
  information.topRows<3>() *= s;
  information.leftCols<3>() *= s;
  const double noise = prior.marker_noise_mm / s;
  const Eigen::SelfAdjointEigenSolver<ReducedMatrix> eigen(noise * noise * information);
  const ReducedVector root = eigen.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  out.weight = root.asDiagonal() * eigen.eigenvectors().transpose();
  return out;
}

PosePriorFit MapUnderPosePrior(const HandModel& model, const PriorSolve& solve, const ParameterPrior& prior,
                               double marker_noise, double gate_chi2, const LeastSquaresFit& plain) {
  PosePriorFit out;
  out.ls = solve(plain.pose, prior);
  out.iterations = out.ls.iterations;
  ReducedPose from_mean = prior.mean;
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
    from_mean[i] = std::clamp(from_mean[i], limits[i].lower, limits[i].upper);
  }
  const LeastSquaresFit alt = solve(from_mean, prior);
  out.iterations += alt.iterations;
  if (alt.final_cost < out.ls.final_cost) out.ls = alt;
  const double marker_cost = out.ls.final_cost - prior.Cost(out.ls.pose);
  out.chi2 = std::max(0.0, 2.0 * (marker_cost - plain.final_cost) / (marker_noise * marker_noise));
  out.rejected = !(out.chi2 <= gate_chi2);
  return out;
}

void AppendPosePriorOutcome(const FitResult& result, double gate_chi2, std::ostringstream* msg) {
  if (!result.pose_prior_used) return;
  if (msg->tellp() > 0) *msg << "; ";
  if (result.pose_prior_rejected) {
    *msg << "pose prior rejected: the markers contradict it (chi2 " << result.pose_prior_chi2 << " > " << gate_chi2
         << ")";
  } else {
    *msg << "pose prior: chi2 " << result.pose_prior_chi2;
  }
}

}  // namespace handfit
