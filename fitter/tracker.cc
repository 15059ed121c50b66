#include "fitter/tracker.h"

#include <algorithm>
#include <cmath>
#include <tuple>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "core/check.h"
#include "core/units.h"
#include "fitter/ray_refine.h"
#include "fitter/refine.h"
#include "hand/joints.h"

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

template <typename Matrix>
Matrix Inverse(const Matrix& m) {
  const Matrix inv = m.ldlt().solve(Matrix::Identity());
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

// `pose` moved by `step` (state coordinates; the rotation by R exp(step)); with `clamp`, the finger
// parameters are kept within their limits.
HandPose Moved(const HandModel& model, const HandPose& pose, const ReducedVector& step, bool clamp = false) {
  ReducedPose r = ToReduced(model, pose, 1e-6);
  for (int i = 0; i < kNumReduced; ++i) r[i] += step[i];
  if (clamp) {
    const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) r[i] = std::clamp(r[i], limits[i].lower, limits[i].upper);
  }
  const Eigen::Vector3d w = step.segment<3>(kRWristRx);
  Eigen::Matrix3d rot = pose.WorldFromWrist().linear();
  if (w.norm() > 0) rot = rot * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  const Eigen::Vector3d phi = EulerXyzFromRotation(rot);
  r[kRWristRx] = phi.x();
  r[kRWristRy] = phi.y();
  r[kRWristRz] = phi.z();
  return ToFull(model, r);
}

// A fit's pose (input units, hand scale s relative to the model's) as the model's reduced pose.
ReducedPose InModelUnits(const HandModel& model, HandPose pose, double s) {
  for (int dof : {kWristTx, kWristTy, kWristTz}) pose[dof] /= s;
  return ToReduced(model, pose, 1e-6);
}

// SmoothTrack over [first, last): one segment, frames in order (any random-access range, so the
// fixed-lag smoother can pass its window without a copy). With `pose_covariances`, the smoothed
// covariances too (the state's, backwards; their pose blocks are returned).
template <typename It>
std::vector<HandPose> SmoothRange(const HandModel& model, It first, It last,
                                  std::vector<ReducedMatrix>* pose_covariances = nullptr) {
  const size_t n = static_cast<size_t>(last - first);
  HANDFIT_CHECK(n > 0, "SmoothTrack: no frames");
  for (size_t k = 1; k < n; ++k) {
    HANDFIT_CHECK(!first[k].restarted, "SmoothTrack: frame " << k << " restarts the track; smooth each segment alone");
  }
  std::vector<HandPose> poses(n);
  poses.back() = first[n - 1].pose;
  ReducedVector velocity = first[n - 1].velocity;
  TrackStateMatrix covariance = first[n - 1].covariance;
  if (pose_covariances != nullptr) {
    pose_covariances->assign(n, ReducedMatrix::Zero());
    pose_covariances->back() = covariance.topLeftCorner<kNumReduced, kNumReduced>();
  }
  for (size_t k = n - 1; k-- > 0;) {
    const TrackedFrame& next = first[k + 1];
    TrackStateVector d;
    d.head<kNumReduced>() =
        ReducedDifference(ToReduced(model, next.predicted_pose, 1e-6), ToReduced(model, poses[k + 1], 1e-6));
    d.tail<kNumReduced>() = velocity - next.predicted_velocity;
    const TrackStateVector step = next.gain * d;
    poses[k] = Moved(model, first[k].pose, step.head<kNumReduced>(), /*clamp=*/true);
    velocity = first[k].velocity + step.tail<kNumReduced>();
    if (pose_covariances != nullptr) {
      // P + C (P_next^s - P_next^-) C^T, where C P_next^- C^T = C F P (C's definition; the unit
      // diagonal of the velocities the state does not hold meets zero rows of F P).
      const TrackStateMatrix& p = first[k].covariance;
      TrackStateMatrix fp = p;
      fp.topRows(kNumReduced) += next.moving.asDiagonal() * p.bottomRows(kNumReduced);
      const TrackStateMatrix c = p - next.gain * fp + next.gain * covariance * next.gain.transpose();
      covariance = 0.5 * (c + c.transpose());
      (*pose_covariances)[k] = covariance.topLeftCorner<kNumReduced, kNumReduced>();
    }
  }
  return poses;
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

void TrackerOptions::SetMotionNoise(std::optional<double> translation_mm, std::optional<double> rotation_deg,
                                    std::optional<double> finger_deg) {
  MotionNoise& wrist = model == MotionModel::kRandomWalk ? motion : acceleration;
  MotionNoise& fingers = model == MotionModel::kConstantVelocity ? acceleration : motion;
  wrist.translation_mm = translation_mm.value_or(wrist.translation_mm);
  wrist.rotation_deg = rotation_deg.value_or(wrist.rotation_deg);
  fingers.finger_deg = finger_deg.value_or(fingers.finger_deg);
}

void TrackerOptions::Check() const {
  HANDFIT_CHECK(fit.method == FitMethod::kRefined,
                "the tracker needs method 'refined', not '" << FitMethodName(fit.method) << "'");
  HANDFIT_CHECK(!fit.finger_prior.has_value() && !fit.pose_prior.has_value(),
                "the tracker's fit options must not hold a finger or pose prior");
  fit.Check();
  // Outside these ranges the filter's information matrices span more than double precision holds
  // (a marker sigma of 1e-6 mm against a motion sd of 1e6 mm): good frames would fail the prior's
  // checks. No camera measures markers better than 0.01 mm, and no hand moves 1 m or 180 deg in
  // one frame.
  HANDFIT_CHECK(
      std::isfinite(marker_noise_mm) && marker_noise_mm >= kMinMarkerNoiseMm && marker_noise_mm <= kMaxMarkerNoiseMm,
      "tracker: marker noise " << ExactNumber(marker_noise_mm) << " mm outside [" << kMinMarkerNoiseMm << ", "
                               << kMaxMarkerNoiseMm << "]");
  for (const auto& [what, m] : {std::pair<const char*, const MotionNoise*>{"motion noise", &motion},
                                {"acceleration noise", &acceleration}}) {
    for (const auto& [name, v, hi] : {std::tuple<const char*, double, double>{"translation", m->translation_mm, 1000.0},
                                      {"rotation", m->rotation_deg, 180.0},
                                      {"finger", m->finger_deg, 180.0}}) {
      HANDFIT_CHECK(std::isfinite(v) && v >= kMinMotionSd && v <= hi,
                    "tracker: " << what << " (" << name << ") " << ExactNumber(v) << " outside [" << kMinMotionSd
                                << ", " << hi << "] (mm or deg per frame)");
    }
  }
  HANDFIT_CHECK(std::isfinite(gate_chi2) && gate_chi2 > 0, "tracker: gate " << gate_chi2 << " must be > 0");
  HANDFIT_CHECK(!max_point_residual_mm || (std::isfinite(*max_point_residual_mm) && *max_point_residual_mm > 0),
                "tracker: max_point_residual_mm " << *max_point_residual_mm << " must be > 0");
}

HandTracker::HandTracker(const HandFitter& fitter, const TrackerOptions& options)
    : fitter_(&fitter), options_(options) {
  options_.Check();
}

void HandTracker::Reset() { estimate_.reset(); }

// 1 for the parameters with a velocity in the state (MotionModel), 0 for those on a random walk.
ReducedVector HandTracker::Moving() const {
  ReducedVector moving = ReducedVector::Zero();
  if (options_.model == MotionModel::kConstantVelocity) moving.setOnes();
  if (options_.model == MotionModel::kConstantVelocityWrist) moving.head<6>().setOnes();
  return moving;
}

// F: the pose moves by its velocity where it has one.
TrackStateMatrix HandTracker::Transition() const {
  TrackStateMatrix f = TrackStateMatrix::Identity();
  f.topRightCorner<kNumReduced, kNumReduced>() = Diagonal(Moving());
  return f;
}

// The prediction for the next frame: F P F^T + Q, where a parameter on a random walk adds motion^2
// to its pose and one with a velocity (Q = a^2 [1/4 1/2; 1/2 1]) the discrete white-noise
// acceleration's terms. The velocity rows of the former stay zero.
HandTracker::Prediction HandTracker::Predict() const {
  Prediction p;
  p.pose = velocity_.isZero() ? *estimate_ : Moved(fitter_->model(), *estimate_, velocity_);
  const ReducedVector moving = Moving();
  const ReducedVector a2 = moving.cwiseProduct(Sd(options_.acceleration).cwiseAbs2());
  const ReducedVector q = 0.25 * a2 + (ReducedVector::Ones() - moving).cwiseProduct(Sd(options_.motion).cwiseAbs2());
  TrackStateMatrix noise = TrackStateMatrix::Zero();
  noise.topLeftCorner<kNumReduced, kNumReduced>() = Diagonal(q);
  noise.bottomLeftCorner<kNumReduced, kNumReduced>() = Diagonal(0.5 * a2);
  noise.topRightCorner<kNumReduced, kNumReduced>() = Diagonal(0.5 * a2);
  noise.bottomRightCorner<kNumReduced, kNumReduced>() = Diagonal(a2);
  const TrackStateMatrix f = Transition();
  p.covariance = f * covariance_ * f.transpose() + noise;
  p.information = Inverse(ReducedMatrix(p.covariance.topLeftCorner<kNumReduced, kNumReduced>()));
  return p;
}

FitResult HandTracker::Track(const MarkerSet& markers, TrackedFrame* frame) {
  MarkerObservations points;
  points.points = markers;
  return Step([&](const FitOptions& o) { return fitter_->Fit(markers, o); }, TargetsOf(points), frame);
}

FitResult HandTracker::Track(const MarkerObservations& observations, TrackedFrame* frame) {
  RayFitOptions ray_options;
  ray_options.hidden_finger = options_.hidden_finger;
  ray_options.max_point_residual_mm = options_.max_point_residual_mm;
  const auto fit = [&](const FitOptions& o) {
    ray_options.fit = o;
    return FitWithRays(*fitter_, observations, ray_options);
  };
  return Step(fit, TargetsOf(observations), frame);
}

// One frame: the fit under the prediction (none when the track restarts), then the update.
FitResult HandTracker::Step(const FitUnderPrior& fit_under, MarkerTargets targets, TrackedFrame* frame) {
  FitOptions options = options_.fit;
  std::optional<Prediction> prediction;
  if (estimate_) {
    prediction = Predict();
    options.pose_prior =
        PosePrior{prediction->pose, prediction->information, options_.marker_noise_mm, options_.gate_chi2};
  }
  const FitResult fit = fit_under(options);
  if (fit.status == FitStatus::kFailed) {
    Reset();
    return fit;
  }
  const bool prior_kept = fit.pose_prior_used && !fit.pose_prior_rejected;
  if (frame != nullptr) {
    if (prior_kept) {
      RecordPrediction(*prediction, frame);  // in place: a TrackedFrame holds two 40 x 40 matrices
    } else {
      *frame = TrackedFrame{};
    }
  }
  DropRaysTheFitDropped(fit, &targets);
  Update(fit, targets, prior_kept ? &*prediction : nullptr);
  if (frame != nullptr) {
    frame->pose = fit.pose;
    frame->velocity = velocity_;
    frame->covariance = covariance_;
  }
  return fit;
}

ReducedMatrix HandTracker::PoseCovariance() const {
  return estimate_ ? ReducedMatrix(covariance_.topLeftCorner<kNumReduced, kNumReduced>()) : ReducedMatrix::Zero();
}

// Before the update: the prediction the frame was fitted under and the gain from the previous
// frame's covariance (still the filter's). The predicted covariance has zero rows for the
// velocities the state does not hold; they are decoupled, so a unit diagonal there leaves the other
// rows of the inverse as they are.
void HandTracker::RecordPrediction(const Prediction& prediction, TrackedFrame* frame) const {
  frame->restarted = false;
  TrackStateMatrix predicted = prediction.covariance;
  predicted.bottomRightCorner<kNumReduced, kNumReduced>() += Diagonal(ReducedVector::Ones() - Moving());
  frame->gain = covariance_ * Transition().transpose() * Inverse(predicted);
  frame->moving = Moving();
  frame->predicted_pose = prediction.pose;
  frame->predicted_velocity = velocity_;
}

// A ray the fit dropped (too far from its site, or contradicted by the points) informs nothing.
void HandTracker::DropRaysTheFitDropped(const FitResult& fit, MarkerTargets* targets) {
  for (int i = 0; i < kNumMarkers; ++i) {
    const bool ray = !targets->weight[i].isZero() && !targets->weight[i].isIdentity();
    if (ray && !fit.fitted_to_ray[i]) targets->weight[i].setZero();
  }
}

// J^T W^T W J / sigma^2 of the markers as the fit weighed them, J in input units (the fitter's model
// scaled to the fit's hand scale).
ReducedMatrix HandTracker::MarkerInformation(const FitResult& fit, const MarkerTargets& targets) const {
  const HandModel& model = fitter_->model();
  const double s = fit.hand_scale / model.scale().uniform;
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  MarkerJacobianMatrix jacobian;
  MarkerSitesAndJacobian(model, InModelUnits(model, fit.pose, s), RotationParam::kLocal, &sites, &jacobian);
  jacobian *= s;
  jacobian.leftCols<3>() /= s;
  for (int i = 0; i < kNumMarkers; ++i) {
    if (targets.weight[i].isIdentity()) continue;  // a point: as it is
    jacobian.middleRows<3>(3 * i) = (targets.weight[i] * jacobian.middleRows<3>(3 * i)).eval();
  }
  const double noise_var = options_.marker_noise_mm * options_.marker_noise_mm;
  return jacobian.transpose() * jacobian / noise_var;
}

// The posterior at the fit. Its pose block S: (prior information + the markers') ^ -1, the prior
// being the prediction's or, when there is none, the initial one. The velocity is conditioned on the
// pose, which alone the markers see: v += A d, A = P_vx P_xx^-1 (predicted blocks), d the fit minus
// the prediction; P_vv -= A P_xv - A S A^T, P_vx = A S. The rows of parameters without a velocity
// stay zero throughout (their a^2 terms are masked out), so the random walk needs no branch.
void HandTracker::Update(const FitResult& fit, const MarkerTargets& targets, const Prediction* prediction) {
  const HandModel& model = fitter_->model();
  const ReducedMatrix markers = MarkerInformation(fit, targets);
  const bool restart = prediction == nullptr;
  const ReducedMatrix prior = restart ? InitialInformation(model) : prediction->information;
  const ReducedMatrix pose_cov = Inverse(ReducedMatrix(markers + prior));
  const ReducedVector moving = Moving();
  TrackStateMatrix cov = TrackStateMatrix::Zero();
  cov.topLeftCorner<kNumReduced, kNumReduced>() = pose_cov;
  if (restart) {
    velocity_.setZero();
    cov.bottomRightCorner<kNumReduced, kNumReduced>() =
        Diagonal(moving.cwiseProduct(Sd(options_.motion).cwiseAbs2()));  // the random walk's size
  } else if (!moving.isZero()) {
    const ReducedMatrix vx = prediction->covariance.bottomLeftCorner<kNumReduced, kNumReduced>();
    const ReducedMatrix vv = prediction->covariance.bottomRightCorner<kNumReduced, kNumReduced>();
    const ReducedMatrix gain = vx * prediction->information;
    const ReducedPose predicted = ToReduced(model, prediction->pose, 1e-6);
    velocity_ += gain * ReducedDifference(predicted, ToReduced(model, fit.pose, 1e-6));
    const ReducedMatrix velocity_cov = vv - gain * vx.transpose() + gain * pose_cov * gain.transpose();
    cov.bottomRightCorner<kNumReduced, kNumReduced>() = 0.5 * (velocity_cov + velocity_cov.transpose());
    cov.bottomLeftCorner<kNumReduced, kNumReduced>() = gain * pose_cov;
    cov.topRightCorner<kNumReduced, kNumReduced>() = (gain * pose_cov).transpose();
  }
  covariance_ = cov;
  estimate_ = fit.pose;
}

// Rauch-Tung-Striebel, backwards: x_k^s = x_k + C (x_{k+1}^s - x_{k+1}^-), with the pose's
// difference and step taken on the manifold like the filter's (ReducedDifference, Moved).
std::vector<HandPose> SmoothTrack(const HandModel& model, const std::vector<TrackedFrame>& frames,
                                  std::vector<ReducedMatrix>* pose_covariances) {
  return SmoothRange(model, frames.begin(), frames.end(), pose_covariances);
}

FixedLagSmoother::FixedLagSmoother(const HandModel& model, int lag, bool with_covariance)
    : model_(&model), lag_(lag), with_covariance_(with_covariance) {
  HANDFIT_CHECK(lag >= 1, "smoother: the lag " << lag << " must be at least one frame");
}

std::vector<FixedLagSmoother::Released> FixedLagSmoother::Add(const TrackedFrame& frame) {
  std::vector<Released> released;
  if (frame.restarted) released = Flush();
  window_.push_back(frame);
  if (static_cast<int>(window_.size()) > lag_) {
    std::vector<ReducedMatrix> covariances;
    const std::vector<HandPose> poses =
        SmoothRange(*model_, window_.begin(), window_.end(), with_covariance_ ? &covariances : nullptr);
    released.push_back({poses.front(), lag_, with_covariance_ ? covariances.front() : ReducedMatrix::Zero()});
    window_.pop_front();
  }
  return released;
}

std::vector<FixedLagSmoother::Released> FixedLagSmoother::Flush() {
  if (window_.empty()) return {};
  std::vector<ReducedMatrix> covariances;
  const std::vector<HandPose> poses =
      SmoothRange(*model_, window_.begin(), window_.end(), with_covariance_ ? &covariances : nullptr);
  std::vector<Released> released;
  for (size_t k = 0; k < poses.size(); ++k) {
    released.push_back({poses[k], static_cast<int>(poses.size() - 1 - k),
                        with_covariance_ ? covariances[k] : ReducedMatrix::Zero()});
  }
  window_.clear();
  return released;
}

FitResult WithSmoothedPose(const HandModel& model, FitResult fit, const HandPose& pose, const MarkerSet& markers) {
  const double s = fit.hand_scale / model.scale().uniform;
  SetFittedPose(model, InModelUnits(model, pose, s), s, markers, &fit);
  fit.message += fit.message.empty() ? "smoothed" : "; smoothed";
  return fit;
}

Json PoseSdToJson(const ReducedMatrix& pose_covariance) {
  const ReducedVector sd = pose_covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
  Json angles = Json::object();
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) angles[DofNames()[ReducedToDof()[i]]] = RadToDeg(sd[i]);
  return {{"wrist_translation_mm", {sd[kRWristTx], sd[kRWristTy], sd[kRWristTz]}},
          {"wrist_rotation_deg", {RadToDeg(sd[kRWristRx]), RadToDeg(sd[kRWristRy]), RadToDeg(sd[kRWristRz])}},
          {"angles_deg", angles}};
}

}  // namespace handfit
