// HandFitter::Fit: the three phases of Lien & Huang §3.2 (wrist, fingers II-V, thumb) and the
// refinement beyond them, for the four methods. The phases themselves are fitter/wrist_fit.cc and
// fitter/finger_fit.cc; docs/fitter.md explains each step and where it goes beyond the paper.

#include "fitter/fitter.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/check.h"
#include "core/stopwatch.h"
#include "core/units.h"
#include "fitter/finger_fit.h"
#include "fitter/finger_prior.h"
#include "fitter/fit_state.h"
#include "fitter/hand_scale.h"
#include "fitter/marker_plausibility.h"
#include "fitter/pose_prior.h"
#include "fitter/refine.h"
#include "fitter/solution_functions.h"
#include "fitter/wrist_fit.h"
#include "hand/kinematics.h"

namespace handfit {

using internal::FingerSolver;
using internal::InitialPose;
using internal::kFingersIIToV;
using internal::LimbFit;
using internal::Measured;
using internal::StepLog;
using internal::TipMarkerOf;
using internal::WristSolver;

namespace {

// Below this distance of the middle tip from the a-b line the exact wrist's roll is undefined.
constexpr double kMinMiddleOffAxisMm = 1.0;

// `generic`'s start: every finger slightly bent (10 deg), the thumb's CMC rotated 20 deg.
ReducedPose NeutralPose(const std::array<JointLimit, kNumReduced>& limits) {
  ReducedPose pose;
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) pose[i] = std::clamp(0.0, limits[i].lower, limits[i].upper);
  for (Finger f : kAllFingers) {
    pose[ReducedParamsOf(f).flex] = DegToRad(10);
    pose[ReducedParamsOf(f).pip] = DegToRad(10);
  }
  pose[kRThumbCmcRot] = std::clamp(DegToRad(20), limits[kRThumbCmcRot].lower, limits[kRThumbCmcRot].upper);
  return pose;
}

}  // namespace

namespace internal {

ReducedPose InitialPose(const std::array<JointLimit, kNumReduced>& limits) {
  ReducedPose pose;
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) pose[i] = std::clamp(0.0, limits[i].lower, limits[i].upper);
  for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing}) {
    pose[ReducedParamsOf(f).flex] = DegToRad(30);
    pose[ReducedParamsOf(f).pip] = DegToRad(45);
  }
  return pose;
}

bool FingerAtLimit(const ReducedPose& pose, const std::array<JointLimit, kNumReduced>& limits, Finger f) {
  const FingerReducedParams fp = ReducedParamsOf(f);
  for (int idx : {fp.abd, fp.flex, fp.pip}) {
    if (idx >= 0 && (pose[idx] <= limits[idx].lower + 1e-9 || pose[idx] >= limits[idx].upper - 1e-9)) return true;
  }
  return false;
}

std::string ClampedTipsNote(const std::array<bool, kNumFingers>& clamped,
                            const std::array<double, kNumFingers>& missed_by_mm, const FitOptions& options) {
  std::ostringstream note;
  note << "tip out of reach, clamped:";
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    if (clamped[i]) note << " " << FingerName(f) << " " << std::round(missed_by_mm[i] * 10.0) / 10.0 << " mm";
  }
  note << " (missed by more than " << options.reach_tolerance_mm << " mm) - "
       << (options.auto_hand_scale || options.hand_scale
               ? "the hand's proportions may differ from the model's, or a marker is off its fingertip (a wrong "
                 "blob?)"
               : "a hand larger than the model? try the hand scale fitted to the markers (--hand-scale auto); or a "
                 "marker is off its fingertip");
  return note.str();
}

// Everything the phases need, built once per model (HandFitter's constructor).
struct FitterParts {
  HandModel model;
  SolutionFunctions functions;
  std::array<JointLimit, kNumReduced> limits{};
  ReducedPose initial;  // §4.3: fingers II-IV bent
  ReducedPose neutral;  // generic's start (fingers)
  FingerSolver limbs;   // keeps references to model and functions
  WristSolver wrist;

  explicit FitterParts(const HandModel& m)
      : model(m), functions(SolutionFunctions::ForModel(m)), limits(ReducedLimits(m)), initial(InitialPose(limits)),
        neutral(NeutralPose(limits)), limbs(model, functions), wrist(model, initial) {}
  FitterParts(const FitterParts&) = delete;
  FitterParts& operator=(const FitterParts&) = delete;
};

}  // namespace internal

struct HandFitter::Impl : internal::FitterParts {
  using FitterParts::FitterParts;
};

HandFitter::HandFitter(const HandModel& model) {
  if (model.side() == Side::kLeft) {
    right_ = std::make_unique<HandFitter>(model.OnSide(Side::kRight));
    left_model_ = std::make_unique<HandModel>(model);
  } else {
    impl_ = std::make_unique<Impl>(model);
  }
}
HandFitter::~HandFitter() = default;
HandFitter::HandFitter(HandFitter&&) noexcept = default;
HandFitter& HandFitter::operator=(HandFitter&&) noexcept = default;
const HandModel& HandFitter::model() const { return left_model_ ? *left_model_ : impl_->model; }
const SolutionFunctions& HandFitter::solution_functions() const { return RightHanded().impl_->functions; }
const HandFitter& HandFitter::RightHanded() const { return right_ ? *right_ : *this; }

FitResult MirrorFitResult(FitResult fit) {
  fit.hand = fit.hand == Side::kLeft ? Side::kRight : Side::kLeft;
  fit.pose = MirrorWristPose(fit.pose);
  for (Eigen::Vector3d& p : fit.fitted_markers) p = MirrorPoint(p);
  for (Eigen::Vector3d& p : fit.keypoints) p = MirrorPoint(p);
  return fit;
}

PosePrior MirrorPosePrior(const PosePrior& prior) {
  // The prior's error coordinates (translation, body-frame rotation vector, fingers) mirror by
  // D = diag(1, 1, -1, -1, -1, 1, 1, ...): t -> M t, and M exp(w) M = exp(-M w).
  PosePrior out = prior;
  out.mean = MirrorWristPose(prior.mean);
  ReducedVector d = ReducedVector::Ones();
  d[kRWristTz] = d[kRWristRx] = d[kRWristRy] = -1.0;
  out.information = d.asDiagonal() * prior.information * d.asDiagonal();
  return out;
}

std::optional<double> EstimateHandScale(const HandModel& model, const MarkerSet& markers) {
  const auto& a = markers.position_mm[kWristMarker];
  const auto& b = markers.position_mm[kPalmMarker];
  if (!a || !b || !a->allFinite() || !b->allFinite()) return std::nullopt;
  const double model_ab = (model.PalmMarkerInWrist() - model.WristMarkerInWrist()).norm();
  const double s = (*b - *a).norm() / model_ab;
  if (!std::isfinite(s) || s <= 0) return std::nullopt;
  return std::clamp(s, 0.5, 2.0) * 1.0;
}

namespace {

using Parts = internal::FitterParts;

// The markers of one fit in the working frame, and what was learnt checking them.
struct FitInput {
  Measured m;
  double s = 1.0;                    // the fitted markers are the input / s (the scale relative to the model's)
  std::vector<std::string> missing;  // names of missing or non-finite markers
  bool middle_on_axis = false;       // the middle tip is within kMinMiddleOffAxisMm of the a-b line
};

// What the phases hand to the outputs: the fitted pose, the steps behind E(j), which fingers were
// clamped, and refined's fit before a prior moved it.
struct PhaseOutcome {
  StepLog log;
  ReducedPose pose;
  std::array<bool, kNumFingers> clamped{};
  std::array<double, kNumFingers> missed_by{};  // each tip's distance the clamping was judged on (working units)
  std::optional<ReducedPose> before_prior;
};

// Which markers are present (the others are left out and named); a failure message when one the
// wrist needs is missing, else empty.
std::string ReadPresence(const MarkerSet& markers, FitInput* in) {
  for (int i = 0; i < kNumMarkers; ++i) {
    const auto& p = markers.position_mm[i];
    in->m.present[i] = p.has_value() && p->allFinite();
    if (!in->m.present[i]) in->missing.push_back(MarkerNames()[i]);
  }
  for (int req : {kWristMarker, kPalmMarker, kMiddleTip}) {
    if (!in->m.present[req]) {
      return "marker '" + MarkerNames()[req] +
             "' is missing or not finite: the wrist fit needs the wrist, palm and middle markers (the middle "
             "fingertip alone fixes the roll about the wrist-palm axis)";
    }
  }
  return "";
}

// The hand scale of the fit relative to the model's, given or 1 (auto: HandFitter::FittedScale).
double ScaleRelativeToModel(const HandModel& model, const FitOptions& options) {
  if (options.hand_scale.has_value()) return *options.hand_scale / model.scale().uniform;
  return 1.0;
}

// A failure message when the markers (working frame) cannot orient the wrist, else empty. Sets
// in->middle_on_axis: a straight middle finger (gestures three, four, open, victory) puts its tip
// near the extension of the a-b line, and with noise it can come within a millimetre of it, where
// the exact wrist's roll (the middle tip in the middle finger's plane) is undefined. The roll is
// then taken from the other fingertips (WristSolver::RollScanWrist); only when every tip is on the
// line is the roll undefined.
std::string WristGeometryProblem(const Parts& im, FitInput* in) {
  const Measured& m = in->m;
  const double ab = (m.p[kPalmMarker] - m.p[kWristMarker]).norm();
  const double model_ab = (im.model.PalmMarkerInWrist() - im.model.WristMarkerInWrist()).norm();
  if (!(ab > 0.1 * model_ab)) {
    return StrCat("wrist and palm markers are ", ab * in->s, " mm apart (the model has ", model_ab * in->s,
                  " mm): coincident markers, cannot orient the wrist");
  }
  const Eigen::Vector3d u = (m.p[kPalmMarker] - m.p[kWristMarker]) / ab;
  auto off_axis_of = [&](int marker) {
    const Eigen::Vector3d d = m.p[marker] - m.p[kWristMarker];
    return (d - d.dot(u) * u).norm();
  };
  const double off_axis = off_axis_of(kMiddleTip);
  in->middle_on_axis = !(off_axis > kMinMiddleOffAxisMm);
  if (!in->middle_on_axis) return "";
  for (int tip : {kThumbTip, kIndexTip, kRingTip, kLittleTip}) {
    if (m.present[tip] && off_axis_of(tip) > kMinMiddleOffAxisMm) return "";
  }
  return StrCat("middle fingertip is ", off_axis * in->s,
                " mm from the wrist-palm line and no other fingertip is off it: collinear markers, the wrist roll is "
                "undefined");
}

// `generic`: Ceres from the neutral pose with the identity wrist on marker a.
void FitGeneric(const Parts& im, const FitInput& in, const FitOptions& options, PhaseOutcome* out,
                FitResult* result) {
  const Stopwatch t0;
  ReducedPose start = im.neutral;
  internal::SetWrist(Eigen::Matrix3d::Identity(), im.wrist.WristTranslation(in.m, Eigen::Matrix3d::Identity()),
                     &start);
  out->log.Add("start", start);
  const LeastSquaresFit ls = CeresLeastSquares(im.model, in.m.p, in.m.present, start, options.max_solver_iterations);
  out->pose = ls.pose;
  result->iterations = ls.iterations;
  result->converged = ls.converged;
  out->log.Add("solve", out->pose);
  result->time.refine_us = t0.ElapsedUs();
}

// Phase 1 (§3.2.1): the paper's alignment search, or the exact wrist's candidates (up to two).
std::vector<Eigen::Matrix3d> WristPhase(const Parts& im, const FitInput& in, const FitOptions& options,
                                        StepLog* log, FitResult* result) {
  const Stopwatch t0;
  std::vector<Eigen::Matrix3d> wrists;
  if (options.method == FitMethod::kPaper) {
    wrists.push_back(im.wrist.PaperWrist(in.m, options.wrist_grid_steps, im.initial, log));
  } else if (in.middle_on_axis) {
    wrists.push_back(im.wrist.RollScanWrist(in.m, im.limbs, im.initial));
  } else {
    wrists = im.wrist.ExactWrist(in.m);
  }
  result->time.wrist_us = t0.ElapsedUs();
  return wrists;
}

// Phase 2 (§3.2.2.1-4): fingers II-V for every wrist candidate.
std::vector<LimbFit> FingersPhase(const Parts& im, const FitInput& in,
                                  const std::vector<Eigen::Matrix3d>& wrists, bool exact_ik, FitResult* result) {
  const Stopwatch t0;
  std::vector<LimbFit> fits;
  for (const Eigen::Matrix3d& r : wrists) {
    fits.push_back(im.limbs.FitFingers(in.m, r, im.wrist.WristTranslation(in.m, r), im.initial, exact_ik));
  }
  result->time.fingers_us = t0.ElapsedUs();
  return fits;
}

// Phase 3 (§3.2.2.5): the thumb, then the best candidate: the one whose fingers II-V reach their
// tips best, the thumb deciding only when the fingers cannot (residuals within 1 mm).
LimbFit ThumbPhase(const Parts& im, const FitInput& in, bool exact_ik, std::vector<LimbFit> fits,
                   FitResult* result) {
  const Stopwatch t0;
  if (fits.size() == 2 && std::abs(fits[0].tip_residual_mm - fits[1].tip_residual_mm) < 1.0) {
    for (LimbFit& lf : fits) im.limbs.FitThumbPhase(in.m, exact_ik, &lf);
  } else {
    if (fits.size() == 2 && fits[1].tip_residual_mm < fits[0].tip_residual_mm) std::swap(fits[0], fits[1]);
    fits.resize(1);
    im.limbs.FitThumbPhase(in.m, exact_ik, &fits[0]);
  }
  result->time.thumb_us = t0.ElapsedUs();
  LimbFit best = std::move(fits[0]);
  if (fits.size() == 2 && fits[1].tip_residual_mm < best.tip_residual_mm) best = std::move(fits[1]);
  return best;
}

// The alternative starts of the refined least squares (docs/fitter.md, "Multi-start"), the
// `count` of lowest marker cost: every exact wrist candidate rolled about the measured a-b line
// by k x 30 deg (k = 0..11), fingers II-V and the thumb re-solved by the exact IK for that
// wrist; `primary` (the exact fit, already a start) is left out. Deterministic.
std::vector<ReducedPose> AlternativeStarts(const Parts& im, const Measured& m,
                                           const std::vector<Eigen::Matrix3d>& wrists, const ReducedPose& primary,
                                           int count) {
  const Eigen::Matrix3d r_primary = internal::WristRotationOf(primary);
  const Eigen::Vector3d axis = (m.p[kPalmMarker] - m.p[kWristMarker]).normalized();
  std::vector<std::pair<double, ReducedPose>> candidates;
  for (size_t w = 0; w < wrists.size(); ++w) {
    for (int k = 0; k < 12; ++k) {
      const Eigen::Matrix3d r = internal::AxisRotation(axis, DegToRad(30.0 * k)) * wrists[w];
      if ((r - r_primary).lpNorm<Eigen::Infinity>() < 1e-9) continue;
      LimbFit lf = im.limbs.FitFingers(m, r, im.wrist.WristTranslation(m, r), im.initial, true);
      im.limbs.FitThumbPhase(m, true, &lf);
      candidates.emplace_back(im.limbs.MarkerCost(m, lf.pose), lf.pose);
    }
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const auto& x, const auto& y) { return x.first < y.first; });
  std::vector<ReducedPose> out;
  for (size_t i = 0; i < candidates.size() && static_cast<int>(out.size()) < count; ++i) {
    out.push_back(candidates[i].second);
  }
  return out;
}

// The least squares from the exact fit `start`; when it leaves an rms marker residual above
// refine_retry_rms_mm, also from the alternative starts: each gets a short probe and is solved to
// the end only when the probe comes within kProbeCostRatio of the best cost so far. Adds the
// solver iterations to *iterations.
LeastSquaresFit MultiStartLeastSquares(const Parts& im, const Measured& m,
                                       const std::vector<Eigen::Matrix3d>& wrists, const ReducedPose& start,
                                       const FitOptions& options, int* iterations) {
  LeastSquaresFit ls = RefineLeastSquares(im.model, m.p, m.present, start, options.max_solver_iterations);
  *iterations += ls.iterations;
  int present_markers = 0;
  for (bool p : m.present) present_markers += p ? 1 : 0;
  const double retry_cost = 0.5 * present_markers * options.refine_retry_rms_mm * options.refine_retry_rms_mm;
  if (!(options.refine_starts > 1 && ls.final_cost > retry_cost)) return ls;
  constexpr int kProbeIterations = 5;
  constexpr double kProbeCostRatio = 1.5;
  for (const ReducedPose& alt_start : AlternativeStarts(im, m, wrists, start, options.refine_starts - 1)) {
    LeastSquaresFit alt = RefineLeastSquares(im.model, m.p, m.present, alt_start,
                                             std::min(kProbeIterations, options.max_solver_iterations));
    *iterations += alt.iterations;
    if (!alt.converged && alt.final_cost < kProbeCostRatio * ls.final_cost) {
      alt = RefineLeastSquares(im.model, m.p, m.present, alt.pose, options.max_solver_iterations);
      *iterations += alt.iterations;
    }
    if (alt.final_cost < ls.final_cost - 1e-9 * (1.0 + ls.final_cost)) ls = alt;
  }
  return ls;
}

// The MAP under the options' pose prior from the plain fit `ls`; unchanged when the gate rejects it.
LeastSquaresFit ApplyPosePrior(const Parts& im, const FitInput& in, const FitOptions& options,
                               const LeastSquaresFit& ls, int* iterations, FitResult* result) {
  const PosePrior& given = *options.pose_prior;
  const auto solve = [&](const ReducedPose& start, const ParameterPrior& prior) {
    RefineTerms terms;
    terms.prior = &prior;
    return RefineLeastSquares(im.model, in.m.p, in.m.present, start, options.max_solver_iterations, terms);
  };
  const PosePriorFit map = MapUnderPosePrior(im.model, solve, ToParameterPrior(im.model, given, in.s),
                                             given.marker_noise_mm / in.s, given.gate_chi2, ls);
  *iterations += map.iterations;
  result->pose_prior_used = true;
  result->pose_prior_rejected = map.rejected;
  result->pose_prior_chi2 = map.chi2;
  return map.rejected ? ls : map.ls;
}

// `refined` (beyond the paper): the least squares over the 20 constrained parameters from the
// exact fit in out->pose, then the MAP under a finger or pose prior when one is given.
void RefinePhase(const Parts& im, const FitInput& in, const FitOptions& options,
                 const std::vector<Eigen::Matrix3d>& wrists, PhaseOutcome* out, FitResult* result) {
  const Stopwatch t0;
  int iterations = 0;
  LeastSquaresFit ls = MultiStartLeastSquares(im, in.m, wrists, out->pose, options, &iterations);
  out->log.Add("refine", ls.pose);
  if (options.finger_prior.has_value()) {
    out->before_prior = ls.pose;
    const internal::PriorFit map =
        internal::FitWithFingerPrior(im.model, in.m.p, in.m.present, *options.finger_prior,
                                     options.finger_prior->marker_noise_mm / in.s, ls, options.max_solver_iterations);
    iterations += map.iterations;
    ls = map.ls;
    result->prior_used = true;
    result->prior_template = map.component;
    out->log.Add("prior", ls.pose);
  }
  if (options.pose_prior.has_value()) {
    out->before_prior = ls.pose;
    ls = ApplyPosePrior(im, in, options, ls, &iterations, result);
    out->log.Add("pose_prior", ls.pose);
  }
  out->pose = ls.pose;
  result->iterations = iterations;
  result->converged = ls.converged;
  result->time.refine_us = t0.ElapsedUs();
  out->clamped = {};
}

// E of Eq. (20) from the fitted tip marker sites (thumb..little).
double ErrorRate(const HandModel& model, const std::array<Eigen::Vector3d, kNumFingers>& tips, const Measured& m,
                 std::array<double, kNumFingers>* tip_distance) {
  double num = 0.0, den = 0.0;
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    const double d = m.present[TipMarkerOf(f)] ? (tips[i] - m.p[TipMarkerOf(f)]).norm() : 0.0;
    if (tip_distance != nullptr) (*tip_distance)[i] = d;
    if (!m.present[TipMarkerOf(f)]) continue;
    num += d;
    den += model.FingerLengthMm(f);
  }
  return den > 0 ? num / den : 0.0;
}

// A tip is out of reach when the fit misses it by more than the reach tolerance and, after a solver
// (refined, generic), a parameter of its finger is at a joint limit; for paper and exact, when its IK
// target was outside the reachable region. With a finger prior, judged on the fit before it: the
// prior moves tips off their markers on purpose, and whether a tip is reachable is the markers'
// property.
void JudgeClamped(const Parts& im, const FitInput& in, const FitOptions& options, const FitResult& result,
                  PhaseOutcome* out) {
  const bool solver = options.method == FitMethod::kRefined || options.method == FitMethod::kGeneric;
  const ReducedPose& judged = out->before_prior ? *out->before_prior : out->pose;
  out->missed_by = result.tip_distance_mm;
  if (out->before_prior) ErrorRate(im.model, im.limbs.TipMarkers(*out->before_prior), in.m, &out->missed_by);
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    if (!(out->missed_by[i] > options.reach_tolerance_mm / in.s)) {
      out->clamped[i] = false;
      continue;
    }
    if (!solver) continue;  // the IK's own verdict
    if (internal::FingerAtLimit(judged, im.limits, f)) out->clamped[i] = true;
  }
}

// The result's pose, markers, keypoints, tip distances, E and E(j), back in the input frame (x s).
void WriteOutputs(const Parts& im, const FitInput& in, const FitOptions& options, PhaseOutcome* out,
                  FitResult* result) {
  const HandPose full = ToFull(im.model, out->pose);
  const HandKinematics kin = ForwardKinematics(im.model, full);
  std::array<Eigen::Vector3d, kNumFingers> fitted_tips;
  for (Finger f : kAllFingers) fitted_tips[FingerIndex(f)] = kin.markers[TipMarkerOf(f)];
  result->error_rate = ErrorRate(im.model, fitted_tips, in.m, &result->tip_distance_mm);
  for (Finger f : kAllFingers) result->tip_measured[FingerIndex(f)] = in.m.present[TipMarkerOf(f)];
  if (options.record_error_steps) {
    FingerSolver::TipCache cache;
    result->error_rate_per_step.reserve(out->log.poses.size());
    for (const ReducedPose& step : out->log.poses) {
      result->error_rate_per_step.push_back(ErrorRate(im.model, im.limbs.TipMarkers(step, &cache), in.m, nullptr));
    }
    result->step_names.assign(out->log.names.begin(), out->log.names.end());
  }
  JudgeClamped(im, in, options, *result, out);
  const double s = in.s;
  result->tip_clamped = out->clamped;
  for (Finger f : kAllFingers) result->finger_guessed[FingerIndex(f)] = !in.m.present[TipMarkerOf(f)];
  result->pose = full;
  result->pose[kWristTx] *= s;
  result->pose[kWristTy] *= s;
  result->pose[kWristTz] *= s;
  for (int i = 0; i < kNumMarkers; ++i) result->fitted_markers[i] = kin.markers[i] * s;
  for (int k = 0; k < kNumKeypoints; ++k) result->keypoints[k] = kin.keypoints[k] * s;
  for (double& d : result->tip_distance_mm) d *= s;
}

// A value rounded to 0.1 for messages.
double Rounded(double mm) { return std::round(mm * 10.0) / 10.0; }

// ": the F finger is guessed, left at the initial pose (...)" for the fingers without a tip marker:
// how they were guessed, in the initial pose's angles (§4.3).
std::string GuessedFingersNote(const ReducedPose& initial, const std::array<bool, kNumFingers>& guessed) {
  std::ostringstream note;
  int count = 0;
  for (Finger f : kAllFingers) {
    if (!guessed[FingerIndex(f)]) continue;
    const FingerReducedParams fp = ReducedParamsOf(f);
    note << (count++ == 0 ? "" : ", ") << FingerName(f);
    const double flex = RadToDeg(initial[fp.flex]), pip = RadToDeg(initial[fp.pip]);
    if (flex == 0.0 && pip == 0.0) {
      note << " straight";
    } else {
      note << " MP " << Rounded(flex) << " deg, PIP " << Rounded(pip) << " deg";
    }
  }
  if (count == 0) return "";
  return StrCat(": finger(s) guessed, left at the initial pose (", note.str(), ")");
}

// The status (ok, partial, clamped) and the message: missing markers, clamped fingers, the roll
// from the other tips, the priors' outcome, a solver at its iteration limit.
void WriteStatus(const FitInput& in, const PhaseOutcome& out, const FitOptions& options, const ReducedPose& initial,
                 FitResult* result) {
  std::vector<std::string> clamped_names;
  for (Finger f : kAllFingers) {
    if (out.clamped[FingerIndex(f)]) clamped_names.push_back(FingerName(f));
  }
  std::ostringstream msg;
  result->status = FitStatus::kOk;
  if (!in.missing.empty()) {
    result->status = FitStatus::kPartial;
    msg << "no 3-D point for marker(s)";
    for (const std::string& n : in.missing) msg << " " << n;
    msg << GuessedFingersNote(initial, result->finger_guessed);
  }
  if (!clamped_names.empty()) {
    if (result->status == FitStatus::kOk) result->status = FitStatus::kClamped;
    if (!in.missing.empty()) msg << "; ";
    std::array<double, kNumFingers> missed_by_mm = out.missed_by;
    for (double& d : missed_by_mm) d *= in.s;
    msg << internal::ClampedTipsNote(out.clamped, missed_by_mm, options);
  }
  if (in.middle_on_axis && options.method != FitMethod::kPaper && options.method != FitMethod::kGeneric) {
    if (msg.tellp() > 0) msg << "; ";
    msg << "middle fingertip within " << kMinMiddleOffAxisMm * in.s
        << " mm of the wrist-palm line: wrist roll from the other fingertips";
  }
  if (result->prior_used) {
    if (msg.tellp() > 0) msg << "; ";
    const FingerPrior& prior = *options.finger_prior;
    const int k = result->prior_template;
    msg << "finger prior: "
        << (k < 0 ? std::string("none of the templates (uniform)")
                  : "template " + (prior.names.empty() ? std::to_string(k) : prior.names[static_cast<size_t>(k)]));
  }
  if (options.pose_prior) AppendPosePriorOutcome(*result, options.pose_prior->gate_chi2, &msg);
  if ((options.method == FitMethod::kRefined || options.method == FitMethod::kGeneric) && !result->converged) {
    if (msg.tellp() > 0) msg << "; ";
    msg << "solver stopped at the iteration limit";
  }
  result->message = msg.str();
}

}  // namespace

FitResult HandFitter::Fit(const MarkerSet& markers, const FitOptions& options) const {
  options.Check();
  if (!right_) return FitRightHand(markers, options);
  FitOptions mirrored = options;
  if (options.pose_prior) mirrored.pose_prior = MirrorPosePrior(*options.pose_prior);
  return MirrorFitResult(right_->FitRightHand(MirrorMarkers(markers), mirrored));
}

// The scale relative to the model's that fits the pose best (fitter/hand_scale.h), from the a-b
// distance's estimate and a refined fit at it; 0 with *failure set when no fit is possible.
double HandFitter::FittedScale(const MarkerSet& markers, const FitOptions& options, std::string* failure) const {
  const Impl& im = *impl_;
  const double start = EstimateHandScale(im.model, markers).value_or(1.0);
  FitOptions at_start = options;
  at_start.auto_hand_scale = false;
  at_start.hand_scale = start * im.model.scale().uniform;
  at_start.method = FitMethod::kRefined;
  at_start.record_error_steps = false;
  at_start.finger_prior.reset();
  at_start.pose_prior.reset();
  const FitResult first = FitRightHand(markers, at_start);
  if (first.status == FitStatus::kFailed) {
    *failure = first.message;
    return 0.0;
  }
  std::array<Eigen::Vector3d, kNumMarkers> measured;
  std::array<bool, kNumMarkers> present{};
  for (int i = 0; i < kNumMarkers; ++i) {
    present[i] = markers.position_mm[i].has_value() && markers.position_mm[i]->allFinite();
    measured[i] = present[i] ? *markers.position_mm[i] : Eigen::Vector3d::Zero();
  }
  HandPose unit_pose = first.pose;
  for (int d = kWristTx; d <= kWristTz; ++d) unit_pose[d] /= start;
  const HandScaleFit fit = FitHandScale(im.model, measured, present, start, ToReduced(im.model, unit_pose, 1e-6),
                                        options.max_solver_iterations);
  return fit.scale;
}

FitResult HandFitter::FitRightHand(const MarkerSet& markers, const FitOptions& options) const {
  const Stopwatch t_start;
  const Impl& im = *impl_;
  FitResult result;
  result.method = options.method;
  result.hand_scale = im.model.scale().uniform;
  for (auto& p : result.fitted_markers) p.setZero();
  for (auto& p : result.keypoints) p.setZero();
  auto fail = [&](const std::string& why) {
    result.status = FitStatus::kFailed;
    result.message = why;
    result.time.total_us = t_start.ElapsedUs();
    return result;
  };
  FitInput in;
  if (const std::string why = ReadPresence(markers, &in); !why.empty()) return fail(why);
  if (const std::string why = ImplausibleMarkers(im.model, markers); !why.empty()) return fail(why);
  if (options.auto_hand_scale) {
    std::string why;
    in.s = FittedScale(markers, options, &why);
    if (!why.empty()) return fail(why);
  } else {
    in.s = ScaleRelativeToModel(im.model, options);
  }
  const double effective = im.model.scale().uniform * in.s;
  if (!(effective >= 0.5 && effective <= 2.0)) {
    return fail(StrCat("hand scale ", effective, options.auto_hand_scale ? " fitted to the markers is" : " is",
                       " outside [0.5, 2]",
                       options.auto_hand_scale && (effective < 0.05 || effective > 20)
                           ? ": are the markers in millimetres? (a hand 1000 times too small or large is one in "
                             "metres labelled mm)"
                           : ""));
  }
  result.hand_scale = effective;
  for (int i = 0; i < kNumMarkers; ++i) {
    in.m.p[i] = in.m.present[i] ? Eigen::Vector3d(*markers.position_mm[i] / in.s) : Eigen::Vector3d::Zero();
  }
  if (const std::string why = WristGeometryProblem(im, &in); !why.empty()) return fail(why);

  PhaseOutcome out;
  if (options.method == FitMethod::kGeneric) {
    FitGeneric(im, in, options, &out, &result);
  } else {
    const bool exact_ik = options.method != FitMethod::kPaper;
    const std::vector<Eigen::Matrix3d> wrists = WristPhase(im, in, options, &out.log, &result);
    LimbFit best = ThumbPhase(im, in, exact_ik, FingersPhase(im, in, wrists, exact_ik, &result), &result);
    if (exact_ik) {  // the exact wrist is logged here, the paper's search logged its own steps
      ReducedPose wrist_only = im.initial;
      for (int i = 0; i < 6; ++i) wrist_only[i] = best.pose[i];
      out.log.Add("wrist", wrist_only);
    }
    out.log.Append(best.log);
    out.pose = best.pose;
    out.clamped = best.clamped;
    result.iterations = 1;
    if (options.method == FitMethod::kRefined) RefinePhase(im, in, options, wrists, &out, &result);
  }
  WriteOutputs(im, in, options, &out, &result);
  WriteStatus(in, out, options, im.initial, &result);
  if (!result.pose.AllFinite()) return fail("internal error: non-finite pose");
  result.time.total_us = t_start.ElapsedUs();
  return result;
}

}  // namespace handfit
