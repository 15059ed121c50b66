#include "fitter/tracker.h"

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "core/check.h"
#include "core/units.h"
#include "fitter/refine.h"

namespace handfit {
namespace {

// Per-parameter standard deviations from a MotionNoise.
ReducedVector Sd(const MotionNoise& m) {
  ReducedVector sd;
  sd.head<3>().setConstant(m.translation_mm);
  sd.segment<3>(kRWristRx).setConstant(DegToRad(m.rotation_deg));
  sd.tail<kNumReduced - kRThumbCmcRot>().setConstant(DegToRad(m.finger_deg));
  return sd;
}

ReducedMatrix Diagonal(const ReducedVector& v) { return v.asDiagonal(); }

ReducedMatrix Inverse(const ReducedMatrix& m) {
  const ReducedMatrix inv = m.ldlt().solve(ReducedMatrix::Identity());
  return 0.5 * (inv + inv.transpose());
}

// The information of a frame without a prior, so that the state stays positive definite where the
// markers say nothing (a missing tip, a weakly observable abduction): a finger parameter uniform
// over its limits (sd = range / sqrt(12)), the wrist within a metre and a radian.
ReducedMatrix InitialInformation(const HandModel& model) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  ReducedVector sd;
  sd.head<3>().setConstant(1000.0);
  sd.segment<3>(kRWristRx).setConstant(1.0);
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) sd[i] = (limits[i].upper - limits[i].lower) / std::sqrt(12.0);
  return Diagonal(sd.cwiseInverse().cwiseAbs2());
}

// `pose` moved by `step` (state coordinates; the rotation by R exp(step)).
HandPose Moved(const HandModel& model, const HandPose& pose, const ReducedVector& step) {
  ReducedPose r = ToReduced(model, pose, 1e-6);
  for (int i = 0; i < kNumReduced; ++i) r[i] += step[i];
  const Eigen::Vector3d w = step.segment<3>(kRWristRx);
  Eigen::Matrix3d rot = pose.WorldFromWrist().linear();
  if (w.norm() > 0) rot = rot * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  const Eigen::Vector3d phi = EulerXyzFromRotation(rot);
  r[kRWristRx] = phi.x();
  r[kRWristRy] = phi.y();
  r[kRWristRz] = phi.z();
  return ToFull(model, r);
}

}  // namespace

std::string MotionModelName(MotionModel model) {
  switch (model) {
    case MotionModel::kRandomWalk: return "random-walk";
    case MotionModel::kConstantVelocity: return "constant-velocity";
    case MotionModel::kConstantVelocityWrist: return "constant-velocity-wrist";
  }
  return "?";
}

MotionModel MotionModelFromName(const std::string& name) {
  for (MotionModel m :
       {MotionModel::kRandomWalk, MotionModel::kConstantVelocity, MotionModel::kConstantVelocityWrist}) {
    if (name == MotionModelName(m)) return m;
  }
  throw std::invalid_argument("unknown motion model '" + name +
                              "' (random-walk, constant-velocity, constant-velocity-wrist)");
}

void TrackerOptions::Check() const {
  HANDFIT_CHECK(fit.method == FitMethod::kRefined,
                "the tracker needs method 'refined', not '" << FitMethodName(fit.method) << "'");
  HANDFIT_CHECK(!fit.finger_prior.has_value() && !fit.pose_prior.has_value(),
                "the tracker's fit options must not hold a finger or pose prior");
  fit.Check();
  HANDFIT_CHECK(std::isfinite(marker_noise_mm) && marker_noise_mm > 0,
                "tracker: marker noise " << marker_noise_mm << " mm must be > 0 and finite");
  for (const auto& [what, m] : {std::pair<const char*, const MotionNoise*>{"motion noise", &motion},
                                {"acceleration noise", &acceleration}}) {
    for (const auto& [name, v] : {std::pair<const char*, double>{"translation", m->translation_mm},
                                  {"rotation", m->rotation_deg},
                                  {"finger", m->finger_deg}}) {
      HANDFIT_CHECK(std::isfinite(v) && v > 0, "tracker: " << what << " (" << name << ") " << v << " must be > 0");
    }
  }
  HANDFIT_CHECK(std::isfinite(gate_chi2) && gate_chi2 > 0, "tracker: gate " << gate_chi2 << " must be > 0");
}

HandTracker::HandTracker(const HandFitter& fitter, const TrackerOptions& options)
    : fitter_(&fitter), options_(options) {
  options_.Check();
}

void HandTracker::Reset() { estimate_.reset(); }

// The prediction for the next frame and its pose covariance. A parameter on a random walk keeps its
// value and adds motion^2; one with a velocity (F = [I I; 0 I], Q = a^2 [1/4 1/2; 1/2 1]) moves by it
// and adds a^2/4: P_xx + P_xv + P_vx + P_vv + Q_x (the velocity blocks are zero for the former). The
// velocity blocks are advanced in Update.
HandTracker::Prediction HandTracker::Predict() const {
  Prediction p;
  p.pose = velocity_.isZero() ? *estimate_ : Moved(fitter_->model(), *estimate_, velocity_);
  const Vector moving = Moving();
  const Vector q = moving.cwiseProduct(0.25 * Sd(options_.acceleration).cwiseAbs2()) +
                   (Vector::Ones() - moving).cwiseProduct(Sd(options_.motion).cwiseAbs2());
  p.covariance = pose_cov_ + cross_cov_ + cross_cov_.transpose() + velocity_cov_ + Diagonal(q);
  p.information = Inverse(p.covariance);
  return p;
}

// 1 for the parameters with a velocity in the state (MotionModel), 0 for those on a random walk.
HandTracker::Vector HandTracker::Moving() const {
  Vector moving = Vector::Zero();
  if (options_.model == MotionModel::kConstantVelocity) moving.setOnes();
  if (options_.model == MotionModel::kConstantVelocityWrist) moving.head<6>().setOnes();
  return moving;
}

FitResult HandTracker::Track(const MarkerSet& markers) {
  FitOptions options = options_.fit;
  std::optional<Prediction> prediction;
  if (estimate_) {
    prediction = Predict();
    options.pose_prior =
        PosePrior{prediction->pose, prediction->information, options_.marker_noise_mm, options_.gate_chi2};
  }
  const FitResult fit = fitter_->Fit(markers, options);
  if (fit.status == FitStatus::kFailed) {
    Reset();
    return fit;
  }
  const bool prior_kept = fit.pose_prior_used && !fit.pose_prior_rejected;
  Update(fit, prior_kept ? &*prediction : nullptr);
  return fit;
}

// J^T J / sigma^2 of the fit's present markers, J in input units (the fitter's model scaled to the
// fit's hand scale).
HandTracker::Matrix HandTracker::MarkerInformation(const FitResult& fit) const {
  const HandModel& model = fitter_->model();
  const double s = fit.hand_scale / model.scale().uniform;
  HandPose in_model = fit.pose;
  for (int dof : {kWristTx, kWristTy, kWristTz}) in_model[dof] /= s;
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  MarkerJacobianMatrix jacobian;
  MarkerSitesAndJacobian(model, ToReduced(model, in_model, 1e-6), RotationParam::kLocal, &sites, &jacobian);
  jacobian *= s;
  jacobian.leftCols<3>() /= s;
  for (Finger f : kAllFingers) {
    if (!fit.tip_measured[FingerIndex(f)]) jacobian.middleRows<3>(3 * (kThumbTip + FingerIndex(f))).setZero();
  }
  const double noise_var = options_.marker_noise_mm * options_.marker_noise_mm;
  return jacobian.transpose() * jacobian / noise_var;
}

// The posterior at the fit. Its pose covariance: (prior information + the markers') ^ -1, the prior
// being the prediction's or, when there is none, the initial one. The velocity is conditioned on the
// pose, which alone the markers see: v += A d, A = P_vx P_xx^-1, with d the fit minus the prediction;
// P_vv -= A P_xv - A S A^T, P_vx = A S, S the new pose covariance. The rows of parameters without a
// velocity stay zero throughout (their a^2 terms are masked out), so the random walk needs no branch.
void HandTracker::Update(const FitResult& fit, const Prediction* prediction) {
  const HandModel& model = fitter_->model();
  const Matrix markers = MarkerInformation(fit);
  const bool restart = prediction == nullptr;
  const Matrix pose_cov = Inverse(markers + (restart ? InitialInformation(model) : prediction->information));
  const Vector moving = Moving();
  if (!moving.isZero()) {
    if (restart) {
      velocity_.setZero();
      velocity_cov_ = Diagonal(moving.cwiseProduct(Sd(options_.motion).cwiseAbs2()));  // the random walk's size
      cross_cov_.setZero();
    } else {
      // The predicted velocity blocks: P_vx + P_vv + a^2/2 and P_vv + a^2.
      const Vector a2 = moving.cwiseProduct(Sd(options_.acceleration).cwiseAbs2());
      const Matrix vx = cross_cov_ + velocity_cov_ + Diagonal(0.5 * a2);
      const Matrix vv = velocity_cov_ + Diagonal(a2);
      const Matrix gain = vx * prediction->information;
      const ReducedPose predicted = ToReduced(model, prediction->pose, 1e-6);
      velocity_ += gain * ReducedDifference(predicted, ToReduced(model, fit.pose, 1e-6));
      velocity_cov_ = vv - gain * vx.transpose() + gain * pose_cov * gain.transpose();
      velocity_cov_ = 0.5 * (velocity_cov_ + velocity_cov_.transpose());
      cross_cov_ = gain * pose_cov;
    }
  }
  pose_cov_ = pose_cov;
  estimate_ = fit.pose;
}

}  // namespace handfit
