#include "fitter/ray_refine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/check.h"
#include "core/units.h"
#include "fitter/fit_state.h"
#include "fitter/pose_prior.h"
#include "hand/kinematics.h"

namespace handfit {
namespace {

using Vec21 = Eigen::Matrix<double, kNumResiduals, 1>;
using Clock = std::chrono::steady_clock;

constexpr int TipOf(Finger f) { return kThumbTip + FingerIndex(f); }

bool HasPoint(const MarkerSet& m, int i) { return m.position_mm[i].has_value() && m.position_mm[i]->allFinite(); }

bool HasRay(const MarkerObservations& o, int i) { return !HasPoint(o.points, i) && o.HasRay(i); }

// Points on the ray at distance `radius` from `centre` (0, 1 or 2 of them, t > 0).
std::vector<Eigen::Vector3d> RaySphere(const MarkerRay& ray, const Eigen::Vector3d& centre, double radius) {
  const Eigen::Vector3d d = ray.direction.normalized();
  const Eigen::Vector3d oc = ray.origin_mm - centre;
  const double b = oc.dot(d), c = oc.squaredNorm() - radius * radius;
  const double disc = b * b - c;
  std::vector<Eigen::Vector3d> out;
  if (disc < 0) return out;
  for (double t : {-b - std::sqrt(disc), -b + std::sqrt(disc)}) {
    if (t > 0) out.push_back(ray.origin_mm + t * d);
  }
  return out;
}

// n directions spread evenly on the unit sphere (Fibonacci lattice; deterministic).
std::vector<Eigen::Vector3d> SphereDirections(int n) {
  std::vector<Eigen::Vector3d> out;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int k = 0; k < n; ++k) {
    const double z = 1.0 - 2.0 * (k + 0.5) / n;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    out.emplace_back(r * std::cos(golden * k), r * std::sin(golden * k), z);
  }
  return out;
}

// Fingers II-V's reduced parameters, k = 0..3.
constexpr std::array<FingerReducedParams, 4> kFingerParams = {
    ReducedParamsOf(Finger::kIndex), ReducedParamsOf(Finger::kMiddle), ReducedParamsOf(Finger::kRing),
    ReducedParamsOf(Finger::kLittle)};

// Sets fingers II-V with no information (no point, no ray for the tip) to the default.
void ApplyHiddenDefault(const HandModel& model, HiddenFingerDefault mode, const std::array<bool, kNumFingers>& informed,
                        ReducedPose* pose) {
  if (mode == HiddenFingerDefault::kInitialPose) return;
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  double flex = 0, pip = 0;
  int n = 0;
  for (int k = 0; k < 4; ++k) {
    if (!informed[k + 1]) continue;
    flex += (*pose)[kFingerParams[k].flex];
    pip += (*pose)[kFingerParams[k].pip];
    ++n;
  }
  for (int k = 0; k < 4; ++k) {
    if (informed[k + 1]) continue;
    const FingerReducedParams& fp = kFingerParams[k];
    if (mode == HiddenFingerDefault::kMidRange) {
      for (int idx : {fp.abd, fp.flex, fp.pip}) {
        if (idx >= 0) (*pose)[idx] = 0.5 * (limits[idx].lower + limits[idx].upper);
      }
    } else if (n > 0) {
      if (fp.abd >= 0) (*pose)[fp.abd] = std::clamp(0.0, limits[fp.abd].lower, limits[fp.abd].upper);
      (*pose)[fp.flex] = std::clamp(flex / n, limits[fp.flex].lower, limits[fp.flex].upper);
      (*pose)[fp.pip] = std::clamp(pip / n, limits[fp.pip].lower, limits[fp.pip].upper);
    }
  }
}

double MicrosSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

}  // namespace

void RayFitOptions::Check() const {
  fit.Check();
  HANDFIT_CHECK(!fit.finger_prior.has_value(),
                "ray fit: a finger prior is not supported with rays (HandFitter::Fit applies it to the points)");
  HANDFIT_CHECK(std::isfinite(max_ray_distance_mm) && max_ray_distance_mm > 0,
                "ray fit: max_ray_distance_mm " << max_ray_distance_mm << " must be positive");
  HANDFIT_CHECK(!max_point_residual_mm || (std::isfinite(*max_point_residual_mm) && *max_point_residual_mm > 0),
                "ray fit: max_point_residual_mm " << *max_point_residual_mm << " must be positive");
}

MarkerTargets TargetsOf(const MarkerObservations& o) {
  MarkerTargets t;
  for (int i = 0; i < kNumMarkers; ++i) {
    t.weight[i].setZero();
    t.target[i].setZero();
    if (HasPoint(o.points, i)) {
      t.weight[i].setIdentity();
      t.target[i] = *o.points.position_mm[i];
    } else if (HasRay(o, i)) {
      const Eigen::Vector3d d = o.rays[i]->direction.normalized();
      t.weight[i] = Eigen::Matrix3d::Identity() - d * d.transpose();
      t.target[i] = o.rays[i]->origin_mm;
    }
  }
  return t;
}

void RayResidualsAndJacobian(const HandModel& model, const ReducedPose& pose, const MarkerTargets& targets,
                             Vec21* residuals, MarkerJacobianMatrix* jacobian) {
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  MarkerSitesAndJacobian(model, pose, RotationParam::kLocal, &sites, jacobian);
  for (int i = 0; i < kNumMarkers; ++i) {
    residuals->segment<3>(3 * i) = targets.weight[i] * (sites[i] - targets.target[i]);
    if (jacobian != nullptr) jacobian->middleRows<3>(3 * i) = targets.weight[i] * jacobian->middleRows<3>(3 * i);
  }
}

LeastSquaresFit RefineWithRays(const HandModel& model, const MarkerTargets& targets, const ReducedPose& start,
                               int max_iterations, const ParameterPrior* prior) {
  const auto evaluate = [&](const ReducedPose& pose, Vec21* residuals, MarkerJacobianMatrix* jacobian) {
    RayResidualsAndJacobian(model, pose, targets, residuals, jacobian);
  };
  return BoundedLevenbergMarquardt(model, evaluate, start, max_iterations, prior);
}

void SetFittedPose(const HandModel& model, const ReducedPose& pose, double scale, const MarkerSet& points,
                   FitResult* result) {
  const HandPose full = ToFull(model, pose);
  const HandKinematics kin = ForwardKinematics(model, full);
  result->pose = full;
  for (int i : {kWristTx, kWristTy, kWristTz}) result->pose[i] *= scale;
  for (int i = 0; i < kNumMarkers; ++i) result->fitted_markers[i] = kin.markers[i] * scale;
  for (int k = 0; k < kNumKeypoints; ++k) result->keypoints[k] = kin.keypoints[k] * scale;
  double num = 0, den = 0;
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    result->tip_measured[i] = HasPoint(points, TipOf(f));
    result->tip_distance_mm[i] =
        result->tip_measured[i] ? (result->fitted_markers[TipOf(f)] - *points.position_mm[TipOf(f)]).norm() : 0.0;
    if (!result->tip_measured[i]) continue;
    num += result->tip_distance_mm[i];
    den += scale * model.FingerLengthMm(f);
  }
  result->error_rate = den > 0 ? num / den : 0.0;
}

namespace {

// The largest distance of a triangulated marker's fitted site from its point (the targets' units).
double MaxPointResidual(const HandModel& model, const MarkerObservations& o, const ReducedPose& pose) {
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  MarkerSitesAndJacobian(model, pose, RotationParam::kLocal, &sites, nullptr);
  double worst = 0;
  for (int i = 0; i < kNumMarkers; ++i) {
    if (HasPoint(o.points, i)) worst = std::max(worst, (sites[i] - *o.points.position_mm[i]).norm());
  }
  return worst;
}

// A wrong blob whose ray the fit can bend to within max_ray_distance_mm pulls the points off theirs.
// When the points' largest residual exceeds `max_point_mm`, each ray in turn is left out; the one
// whose removal brings that residual under the bound and under half of what it was is dropped (the
// best such), its solve kept. Returns the dropped marker, or -1. Units: the targets' (markers / s).
int DropTheRayThePointsContradict(const HandModel& model, const MarkerObservations& o, double max_point_mm,
                                  int max_iterations, MarkerTargets* targets, LeastSquaresFit* best,
                                  int* iterations) {
  const double before = MaxPointResidual(model, o, best->pose);
  if (before <= max_point_mm) return -1;
  int dropped = -1;
  double lowest = std::min(max_point_mm, 0.5 * before);
  LeastSquaresFit kept;
  for (int i = 0; i < kNumMarkers; ++i) {
    if (!HasRay(o, i) || targets->weight[i].isZero()) continue;
    MarkerTargets without = *targets;
    without.weight[i].setZero();
    const LeastSquaresFit ls = RefineWithRays(model, without, best->pose, max_iterations);
    *iterations += ls.iterations;
    const double after = MaxPointResidual(model, o, ls.pose);
    if (after < lowest) lowest = after, dropped = i, kept = ls;
  }
  if (dropped >= 0) {
    targets->weight[dropped].setZero();
    *best = kept;
  }
  return dropped;
}

// Where the least squares starts, in the fitter's unscaled frame (markers / scale).
struct RayFitStarts {
  std::vector<ReducedPose> poses;
  FitResult base;      // the exact fit of the points, whose E steps the result extends
  double scale = 1.0;  // the markers' size relative to the model's
  int tried = 0;       // wrist starts tried when wrist, palm or middle has no point
  std::optional<FitResult> failure;  // no start: the result to return
};

bool CriticalMarkerMissing(const MarkerSet& pts) {
  return !HasPoint(pts, kWristMarker) || !HasPoint(pts, kPalmMarker) || !HasPoint(pts, kMiddleTip);
}

ReducedPose UnscaledReduced(const HandModel& model, const FitResult& r, double scale) {
  HandPose p = r.pose;
  for (int i : {kWristTx, kWristTy, kWristTz}) p[i] /= scale;
  return ToReduced(model, p, 1e-6);
}

// Wrist, palm and middle have points: one start, the exact phases' fit.
RayFitStarts StartFromThePoints(const HandFitter& fitter, const MarkerSet& pts, const FitOptions& exact,
                                const FitOptions& given) {
  RayFitStarts starts;
  starts.base = fitter.Fit(pts, exact);
  if (starts.base.status == FitStatus::kFailed) {
    starts.failure = fitter.Fit(pts, given);
    return starts;
  }
  starts.scale = starts.base.hand_scale / fitter.model().scale().uniform;
  starts.poses.push_back(UnscaledReduced(fitter.model(), starts.base, starts.scale));
  return starts;
}

// Palm or middle without a point: the exact phases from every completion of the marker set with
// palm positions (its ray's, or a sphere's around the wrist marker) and middle tips on its ray.
RayFitStarts StartsFromTheWristMarker(const HandFitter& fitter, const MarkerObservations& observations,
                                      const FitOptions& exact, const RayFitOptions& options) {
  const HandModel& model = fitter.model();
  const MarkerSet& pts = observations.points;
  const FitOptions& given = options.fit;
  RayFitStarts starts;
  if (!options.multi_start_wrist || !HasPoint(pts, kWristMarker)) {
    starts.failure = fitter.Fit(pts, given);
    return starts;
  }
  double& s = starts.scale;
  if (given.hand_scale.has_value() && !given.auto_hand_scale) s = *given.hand_scale / model.scale().uniform;
  const Eigen::Vector3d a = *pts.position_mm[kWristMarker];
  const HandKinematics rest = ForwardKinematics(model, HandPose());
  const double ab_mm = s * (rest.markers[kPalmMarker] - rest.markers[kWristMarker]).norm();
  const double reach_mm = s * (rest.markers[kMiddleTip] - rest.markers[kWristMarker]).norm();
  std::vector<Eigen::Vector3d> palms, middles;
  if (HasPoint(pts, kPalmMarker)) {
    palms.push_back(*pts.position_mm[kPalmMarker]);
  } else if (HasRay(observations, kPalmMarker)) {
    palms = RaySphere(*observations.rays[kPalmMarker], a, ab_mm);
  } else {
    const int directions = HasPoint(pts, kMiddleTip) ? 64 : 24;
    for (const Eigen::Vector3d& d : SphereDirections(directions)) palms.push_back(a + ab_mm * d);
  }
  if (HasPoint(pts, kMiddleTip)) {
    middles.push_back(*pts.position_mm[kMiddleTip]);
  } else if (HasRay(observations, kMiddleTip)) {
    for (double f : {0.5, 0.6, 0.7, 0.8, 0.9, 1.0}) {
      for (const Eigen::Vector3d& p : RaySphere(*observations.rays[kMiddleTip], a, f * reach_mm)) middles.push_back(p);
    }
  }
  FitOptions start_options = exact;
  start_options.record_error_steps = false;
  start_options.auto_hand_scale = false;
  start_options.hand_scale = model.scale().uniform * s;
  for (const Eigen::Vector3d& b : palms) {
    for (const Eigen::Vector3d& c : middles) {
      MarkerSet filled = pts;
      filled.position_mm[kPalmMarker] = b;
      filled.position_mm[kMiddleTip] = c;
      const FitResult r = fitter.Fit(filled, start_options);
      ++starts.tried;
      if (r.status != FitStatus::kFailed) starts.poses.push_back(UnscaledReduced(model, r, s));
    }
  }
  if (starts.poses.empty()) {
    starts.failure = fitter.Fit(pts, given);
    starts.failure->message +=
        "; no usable wrist start from the rays / palm sphere (" + std::to_string(starts.tried) + " tried)";
  }
  starts.base.status = FitStatus::kPartial;
  return starts;
}

// The observations in the fitter's unscaled frame.
MarkerObservations Unscaled(const MarkerObservations& observations, double scale) {
  MarkerObservations scaled = observations;
  for (auto& p : scaled.points.position_mm) {
    if (p) *p /= scale;
  }
  for (auto& r : scaled.rays) {
    if (r) r->origin_mm /= scale;
  }
  return scaled;
}

// The lowest-cost least squares over the starts.
LeastSquaresFit SolveFromStarts(const HandModel& model, const MarkerTargets& targets,
                                const std::vector<ReducedPose>& starts, int max_iterations, int* iterations) {
  LeastSquaresFit best;
  best.final_cost = std::numeric_limits<double>::infinity();
  for (const ReducedPose& start : starts) {
    const LeastSquaresFit ls = RefineWithRays(model, targets, start, max_iterations);
    *iterations += ls.iterations;
    if (ls.final_cost < best.final_cost) best = ls;
  }
  return best;
}

// A ray farther than `max_distance` from its fitted site is a wrong blob in that view: dropped and
// the solve repeated (two rounds). Returns the dropped markers' names. Units: the targets'.
std::vector<std::string> DropFarRays(const HandModel& model, const MarkerObservations& scaled, double scale,
                                     double max_distance_mm, int max_iterations, MarkerTargets* targets,
                                     LeastSquaresFit* best, int* iterations) {
  std::vector<std::string> dropped;
  for (int round = 0; round < 2; ++round) {
    std::array<Eigen::Vector3d, kNumMarkers> sites;
    MarkerSitesAndJacobian(model, best->pose, RotationParam::kLocal, &sites, nullptr);
    bool any = false;
    for (int i = 0; i < kNumMarkers; ++i) {
      if (!HasRay(scaled, i) || targets->weight[i].isZero()) continue;
      if ((targets->weight[i] * (sites[i] - targets->target[i])).norm() * scale > max_distance_mm) {
        targets->weight[i].setZero();
        dropped.push_back(MarkerNames()[i]);
        any = true;
      }
    }
    if (!any) break;
    *best = RefineWithRays(model, *targets, best->pose, max_iterations);
    *iterations += best->iterations;
  }
  return dropped;
}

// The pose prior (the tracker's prediction): the MAP of points, rays and prior, gated like Fit's
// (fitter/pose_prior.h). Records the outcome in `result`; returns whether the prior was kept (then
// `best` is the MAP).
bool ApplyPosePrior(const HandModel& model, const MarkerTargets& targets, const FitOptions& fo, double scale,
                    LeastSquaresFit* best, FitResult* result, int* iterations) {
  const PosePrior& given = *fo.pose_prior;
  const auto solve = [&](const ReducedPose& start, const ParameterPrior& prior) {
    return RefineWithRays(model, targets, start, fo.max_solver_iterations, &prior);
  };
  const PosePriorFit map = MapUnderPosePrior(model, solve, ToParameterPrior(model, given, scale),
                                             given.marker_noise_mm / scale, given.gate_chi2, *best);
  *iterations += map.iterations;
  result->pose_prior_used = true;
  result->pose_prior_rejected = map.rejected;
  result->pose_prior_chi2 = map.chi2;
  if (!map.rejected) *best = map.ls;
  return !map.rejected;
}

// What the fit did beyond Fit's phases, for the message.
struct RayFitLog {
  std::vector<std::string> dropped_far;  // rays farther than max_ray_distance_mm
  int contradicted = -1;                 // the ray the points contradicted, or -1
  bool critical_missing = false;
  size_t starts = 0;
  int tried = 0;
};

// How a finger that no marker informs was placed.
std::string HiddenFingerPlacement(HiddenFingerDefault mode, bool prior_kept) {
  if (prior_kept) return "held at the tracker's prediction from the previous frames";
  switch (mode) {
    case HiddenFingerDefault::kInitialPose:
      return "left at the initial pose (fingers II-IV MP 30 deg, PIP 45 deg; little finger and thumb straight)";
    case HiddenFingerDefault::kNeighbourMean: return "bent like the measured neighbours (their mean MP and PIP)";
    case HiddenFingerDefault::kMidRange: return "at the middle of each joint's range";
  }
  return "";
}

std::string RayFitMessage(const MarkerSet& pts, const MarkerTargets& targets, const RayFitOptions& options,
                          const RayFitLog& log, const FitResult& result, bool converged, bool prior_kept) {
  std::ostringstream msg;
  std::vector<std::string> no_point, on_ray;
  for (int i = 0; i < kNumMarkers; ++i) {
    if (HasPoint(pts, i)) continue;
    no_point.push_back(MarkerNames()[i]);
    if (!targets.weight[i].isZero()) on_ray.push_back(MarkerNames()[i]);
  }
  if (!no_point.empty()) {
    msg << "no 3-D point for marker(s)";
    for (const std::string& n : no_point) msg << " " << n;
    if (!on_ray.empty()) {
      msg << "; fitted to the camera ray of";
      for (const std::string& n : on_ray) msg << " " << n;
      msg << " (seen in one view: the depth along the ray comes from the hand model)";
    }
  }
  std::string guessed;
  for (Finger f : kAllFingers) {
    if (result.finger_guessed[FingerIndex(f)]) guessed += " " + FingerName(f);
  }
  if (!guessed.empty()) {
    msg << "; finger(s) guessed, seen in neither view:" << guessed << ", "
        << HiddenFingerPlacement(options.hidden_finger, prior_kept);
  }
  if (!log.dropped_far.empty()) {
    msg << "; ray(s) dropped, farther than " << options.max_ray_distance_mm << " mm from the fit:";
    for (const std::string& n : log.dropped_far) msg << " " << n;
  }
  if (log.contradicted >= 0) {
    msg << "; ray dropped, the points contradict it (a point over " << *options.max_point_residual_mm
        << " mm off with it): " << MarkerNames()[log.contradicted];
  }
  bool any_clamped = false;
  for (bool c : result.tip_clamped) any_clamped = any_clamped || c;
  if (any_clamped)
    msg << (msg.tellp() > 0 ? "; " : "")
        << internal::ClampedTipsNote(result.tip_clamped, result.tip_distance_mm, options.fit);
  if (log.critical_missing) msg << "; wrist from the best of " << log.starts << " starts (" << log.tried << " tried)";
  if (options.fit.pose_prior) AppendPosePriorOutcome(result, options.fit.pose_prior->gate_chi2, &msg);
  if (!converged) msg << "; solver stopped at the iteration limit";
  return msg.str();
}

}  // namespace

FitResult FitWithRays(const HandFitter& fitter, const MarkerObservations& observations, const RayFitOptions& options) {
  options.Check();
  if (fitter.model().side() == Side::kLeft) {  // the mirrored right hand's fit, mirrored back
    RayFitOptions mirrored = options;
    if (options.fit.pose_prior) mirrored.fit.pose_prior = MirrorPosePrior(*options.fit.pose_prior);
    return MirrorFitResult(FitWithRays(fitter.RightHanded(), MirrorObservations(observations), mirrored));
  }
  const Clock::time_point t_start = Clock::now();
  const FitOptions& fo = options.fit;
  if (fo.method != FitMethod::kRefined) return fitter.Fit(observations.points, fo);
  const HandModel& model = fitter.model();
  const MarkerSet& pts = observations.points;
  RayFitLog log;
  log.critical_missing = CriticalMarkerMissing(pts);
  if (!log.critical_missing && observations.NumRays() == 0 &&
      options.hidden_finger == HiddenFingerDefault::kInitialPose) {
    return fitter.Fit(pts, fo);
  }
  FitOptions exact = fo;  // the starts: the exact phases, without the prior (applied to the least squares below)
  exact.method = FitMethod::kExact;
  exact.pose_prior.reset();
  const RayFitStarts starts = log.critical_missing ? StartsFromTheWristMarker(fitter, observations, exact, options)
                                                   : StartFromThePoints(fitter, pts, exact, fo);
  if (starts.failure) return *starts.failure;
  const double s = starts.scale;
  log.starts = starts.poses.size();
  log.tried = starts.tried;

  const MarkerObservations scaled = Unscaled(observations, s);
  MarkerTargets targets = TargetsOf(scaled);
  int total_iterations = 0;
  LeastSquaresFit best = SolveFromStarts(model, targets, starts.poses, fo.max_solver_iterations, &total_iterations);
  log.dropped_far = DropFarRays(model, scaled, s, options.max_ray_distance_mm, fo.max_solver_iterations, &targets,
                                &best, &total_iterations);
  if (options.max_point_residual_mm) {
    log.contradicted = DropTheRayThePointsContradict(model, scaled, *options.max_point_residual_mm / s,
                                                     fo.max_solver_iterations, &targets, &best, &total_iterations);
  }
  // The result, in the input frame (x s). A kept pose prior also holds the fingers no marker
  // informs, so the hidden-finger default is not applied then.
  FitResult result;
  const bool prior_kept = fo.pose_prior && ApplyPosePrior(model, targets, fo, s, &best, &result, &total_iterations);
  for (int i = 0; i < kNumMarkers; ++i) result.fitted_to_ray[i] = HasRay(scaled, i) && !targets.weight[i].isZero();
  std::array<bool, kNumFingers> informed{};
  for (Finger f : kAllFingers) informed[FingerIndex(f)] = !targets.weight[TipOf(f)].isZero();
  if (!prior_kept) ApplyHiddenDefault(model, options.hidden_finger, informed, &best.pose);
  for (Finger f : kAllFingers) result.finger_guessed[FingerIndex(f)] = !informed[FingerIndex(f)];
  result.method = FitMethod::kRefined;
  result.hand_scale = model.scale().uniform * s;
  SetFittedPose(model, best.pose, s, pts, &result);
  if (fo.record_error_steps) {
    result.error_rate_per_step = starts.base.error_rate_per_step;
    result.step_names = starts.base.step_names;
    result.error_rate_per_step.push_back(result.error_rate);
    result.step_names.push_back("refine_rays");
  }
  result.iterations = total_iterations;
  result.converged = best.converged;
  bool all_points = true;
  for (int i = 0; i < kNumMarkers; ++i) all_points = all_points && HasPoint(pts, i);
  // Out of reach, as Fit judges it: a triangulated tip missed by more than the tolerance, its finger at a limit.
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  bool any_clamped = false;
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    result.tip_clamped[i] = result.tip_measured[i] && result.tip_distance_mm[i] > fo.reach_tolerance_mm &&
                            internal::FingerAtLimit(best.pose, limits, f);
    any_clamped = any_clamped || result.tip_clamped[i];
  }
  result.status = !all_points ? FitStatus::kPartial : any_clamped ? FitStatus::kClamped : FitStatus::kOk;
  if (!result.pose.AllFinite()) {
    FitResult fail;
    fail.status = FitStatus::kFailed;
    fail.method = FitMethod::kRefined;
    fail.message = "internal error: non-finite pose in the ray fit";
    return fail;
  }
  result.message = RayFitMessage(pts, targets, options, log, result, best.converged, prior_kept);
  result.time.refine_us = MicrosSince(t_start);
  result.time.total_us = result.time.refine_us;
  return result;
}

FitResult FitObservations(const HandFitter& fitter, const MarkerObservations& observations,
                          const FitOptions& options) {
  if (observations.NumRays() == 0) return fitter.Fit(observations.points, options);
  if (options.method == FitMethod::kRefined && !options.finger_prior) {
    RayFitOptions ray_options;
    ray_options.fit = options;
    return FitWithRays(fitter, observations, ray_options);
  }
  FitResult fit = fitter.Fit(observations.points, options);
  std::string unused;
  for (int m = 0; m < kNumMarkers; ++m) {
    if (observations.HasRay(m)) unused += (unused.empty() ? "" : ", ") + MarkerNames()[m];
  }
  const std::string why = options.finger_prior ? "the finger prior fits the triangulated markers only"
                                              : "method " + FitMethodName(options.method) +
                                                    " fits the triangulated markers only; refined fits the rays too";
  fit.message += "; the one-view rays of " + unused + " are not used (" + why + ")";
  return fit;
}

}  // namespace handfit
