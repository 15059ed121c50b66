// FitOptions and the priors' checks, method and status names, FitResult::Summary (fitter/fitter.h).

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Cholesky>

#include "core/check.h"
#include "fitter/fitter.h"

namespace handfit {

FitMethod FitMethodFromName(const std::string& name) {
  for (FitMethod m : kAllFitMethods) {
    if (FitMethodName(m) == name) return m;
  }
  throw std::invalid_argument("unknown fit method '" + name + "' (allowed: paper, exact, refined, generic)");
}

std::string FitMethodName(FitMethod method) {
  switch (method) {
    case FitMethod::kPaper: return "paper";
    case FitMethod::kExact: return "exact";
    case FitMethod::kRefined: return "refined";
    case FitMethod::kGeneric: return "generic";
  }
  return "unknown";
}

std::string FitStatusName(FitStatus status) {
  switch (status) {
    case FitStatus::kOk: return "ok";
    case FitStatus::kClamped: return "clamped";
    case FitStatus::kPartial: return "partial";
    case FitStatus::kFailed: return "failed";
  }
  return "unknown";
}

void PosePrior::Check() const {
  HANDFIT_CHECK(mean.AllFinite(), "pose prior: the mean pose has a non-finite value");
  HANDFIT_CHECK(information.allFinite(), "pose prior: the information matrix has a non-finite entry");
  HANDFIT_CHECK(information.isApprox(information.transpose(), 1e-9) || information.isZero(),
                "pose prior: the information matrix is not symmetric");
  // The pivoted LDL^T keeps the inertia (Sylvester): D has a negative entry iff the matrix has a
  // negative eigenvalue. Cheaper than the eigen-decomposition ToParameterPrior does anyway.
  using Matrix = Eigen::Matrix<double, kNumReduced, kNumReduced>;
  const double smallest = Eigen::LDLT<Matrix>(information).vectorD().minCoeff();
  HANDFIT_CHECK(smallest >= -1e-9 * std::max(1.0, information.cwiseAbs().maxCoeff()),
                "pose prior: the information matrix is not positive semi-definite (pivot " << smallest << ")");
  HANDFIT_CHECK(std::isfinite(marker_noise_mm) && marker_noise_mm > 0,
                "pose prior: marker noise " << marker_noise_mm << " mm must be > 0 and finite");
  HANDFIT_CHECK(std::isfinite(gate_chi2) && gate_chi2 > 0, "pose prior: gate " << gate_chi2 << " must be > 0");
}

void FitOptions::Check() const {
  if (hand_scale.has_value()) {
    HANDFIT_CHECK(std::isfinite(*hand_scale) && *hand_scale >= 0.5 && *hand_scale <= 2.0,
                  "hand scale " << ExactNumber(*hand_scale) << " outside [0.5, 2]");
  }
  HANDFIT_CHECK(wrist_grid_steps >= 4 && wrist_grid_steps <= 720,
                "wrist grid steps " << wrist_grid_steps << " outside [4, 720]");
  HANDFIT_CHECK(max_solver_iterations >= 1 && max_solver_iterations <= 100000,
                "max solver iterations " << max_solver_iterations << " outside [1, 100000]");
  HANDFIT_CHECK(refine_starts >= 1 && refine_starts <= 64, "refine starts " << refine_starts << " outside [1, 64]");
  HANDFIT_CHECK(std::isfinite(refine_retry_rms_mm) && refine_retry_rms_mm >= 0,
                "refine retry rms " << refine_retry_rms_mm << " mm is negative or not finite");
  HANDFIT_CHECK(std::isfinite(reach_tolerance_mm) && reach_tolerance_mm >= 0,
                "reach tolerance " << reach_tolerance_mm << " mm is negative or not finite");
  if (finger_prior.has_value()) {
    HANDFIT_CHECK(method == FitMethod::kRefined,
                  "a finger prior needs method 'refined', not '" << FitMethodName(method) << "'");
    finger_prior->Check();
  }
  if (pose_prior.has_value()) {
    HANDFIT_CHECK(method == FitMethod::kRefined,
                  "a pose prior needs method 'refined', not '" << FitMethodName(method) << "'");
    HANDFIT_CHECK(!finger_prior.has_value(), "a pose prior and a finger prior cannot be combined");
    pose_prior->Check();
  }
}

std::string FitResult::Summary() const {
  double max_tip = 0.0;
  for (double d : tip_distance_mm) max_tip = std::max(max_tip, d);
  std::ostringstream s;
  s << FitStatusName(status) << " method=" << FitMethodName(method) << " E=" << error_rate
    << " max_tip_mm=" << max_tip << " iterations=" << iterations << " time_us=" << time.total_us;
  if (!message.empty()) s << " (" << message << ")";
  return s.str();
}

}  // namespace handfit
