#include "fitter/tracker.h"

#include <cmath>

#include <Eigen/Cholesky>

#include "core/check.h"
#include "core/units.h"
#include "fitter/refine.h"

namespace handfit {
namespace {

// The information of a frame without a prior, so that the state stays positive definite where the
// markers say nothing (a missing tip, a weakly observable abduction): a finger parameter uniform
// over its limits (sd = range / sqrt(12)), the wrist within a metre and a radian.
ReducedMatrix InitialInformation(const HandModel& model) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  ReducedVector sd;
  sd.head<3>().setConstant(1000.0);
  sd.segment<3>(kRWristRx).setConstant(1.0);
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) sd[i] = (limits[i].upper - limits[i].lower) / std::sqrt(12.0);
  return sd.cwiseInverse().cwiseAbs2().asDiagonal();
}

}  // namespace

void TrackerOptions::Check() const {
  HANDFIT_CHECK(fit.method == FitMethod::kRefined,
                "the tracker needs method 'refined', not '" << FitMethodName(fit.method) << "'");
  HANDFIT_CHECK(!fit.finger_prior.has_value() && !fit.pose_prior.has_value(),
                "the tracker's fit options must not hold a finger or pose prior");
  fit.Check();
  HANDFIT_CHECK(std::isfinite(marker_noise_mm) && marker_noise_mm > 0,
                "tracker: marker noise " << marker_noise_mm << " mm must be > 0 and finite");
  for (const auto& [name, v] : {std::pair<const char*, double>{"translation", motion.translation_mm},
                                {"rotation", motion.rotation_deg},
                                {"finger", motion.finger_deg}}) {
    HANDFIT_CHECK(std::isfinite(v) && v > 0, "tracker: motion noise (" << name << ") " << v << " must be > 0");
  }
  HANDFIT_CHECK(std::isfinite(gate_chi2) && gate_chi2 > 0, "tracker: gate " << gate_chi2 << " must be > 0");
}

HandTracker::HandTracker(const HandFitter& fitter, const TrackerOptions& options)
    : fitter_(&fitter), options_(options), covariance_(ReducedMatrix::Zero()) {
  options_.Check();
}

void HandTracker::Reset() { estimate_.reset(); }

FitResult HandTracker::Track(const MarkerSet& markers) {
  FitOptions options = options_.fit;
  ReducedMatrix prior_information;
  if (estimate_) {
    ReducedVector q;
    q.head<3>().setConstant(options_.motion.translation_mm);
    q.segment<3>(kRWristRx).setConstant(DegToRad(options_.motion.rotation_deg));
    q.tail<kNumReduced - kRThumbCmcRot>().setConstant(DegToRad(options_.motion.finger_deg));
    const ReducedMatrix predicted = covariance_ + ReducedMatrix(q.cwiseAbs2().asDiagonal());
    prior_information = predicted.ldlt().solve(ReducedMatrix::Identity());
    prior_information = 0.5 * (prior_information + prior_information.transpose());
    options.pose_prior = PosePrior{*estimate_, prior_information, options_.marker_noise_mm, options_.gate_chi2};
  }
  const FitResult fit = fitter_->Fit(markers, options);
  if (fit.status == FitStatus::kFailed) {
    Reset();
    return fit;
  }
  const bool prior_kept = fit.pose_prior_used && !fit.pose_prior_rejected;
  Update(fit, prior_kept ? &prior_information : nullptr);
  return fit;
}

// The posterior at the fit: the prior's information (or the initial one) plus the markers'
// J^T J / sigma^2, with J in input units (the fitter's model scaled to the fit's hand scale).
void HandTracker::Update(const FitResult& fit, const ReducedMatrix* prior_information) {
  const HandModel& model = fitter_->model();
  const double s = fit.hand_scale / model.scale().uniform;
  HandPose in_model = fit.pose;
  for (int dof : {kWristTx, kWristTy, kWristTz}) in_model[dof] /= s;
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  MarkerJacobianMatrix jacobian;
  MarkerSitesAndJacobian(model, ToReduced(model, in_model, 1e-6), RotationParam::kLocal, &sites, &jacobian);
  jacobian *= s;
  jacobian.leftCols<3>() /= s;
  for (int i = 0; i < kNumMarkers; ++i) {
    const int finger_tip = i - kThumbTip;
    const bool present = finger_tip < 0 ? true : fit.tip_measured[static_cast<size_t>(finger_tip)];
    if (!present) jacobian.middleRows<3>(3 * i).setZero();
  }
  const double noise_var = options_.marker_noise_mm * options_.marker_noise_mm;
  ReducedMatrix information = jacobian.transpose() * jacobian / noise_var;
  information += prior_information != nullptr ? *prior_information : InitialInformation(model);
  covariance_ = information.ldlt().solve(ReducedMatrix::Identity());
  covariance_ = 0.5 * (covariance_ + covariance_.transpose());
  estimate_ = fit.pose;
}

}  // namespace handfit
