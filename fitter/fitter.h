#pragma once
// Fitting the 27-DOF hand model to seven measured 3-D markers (Lien & Huang 1998, §2-3).
//
// Methods (docs/fitter.md has the details and what goes beyond the paper):
//   paper    the three phases of §3.2 (wrist, fingers II-V, thumb) with the regression IK of the
//            solution functions (Eq. 7-10): approximate by design. The regression IK alone errs by
//            about 1.5 deg over the §4.2 grid (Fig. 13); the whole fit's error is dominated by the
//            alignment measure's wrist, large on spread fingers (docs/fitter.md, "Phase 1: wrist");
//   exact    the same phases with the exact planar finger IK (machine precision) and an exact
//            closed-form wrist (a->b direction + middle-finger plane): recovers noise-free poses;
//   refined  nonlinear least squares over the 20 reduced parameters on all marker residuals,
//            started from `exact` (best on noisy markers);
//   generic  the baseline without the paper: Ceres Levenberg-Marquardt over the same 20
//            parameters from a neutral start pose.
// Input markers may be in any rigid frame (mm); every output position is in that frame.
//
// Errors: bad options throw std::invalid_argument (tier 1). A fit never throws on numerical
// trouble: degenerate, missing or unreachable markers are reported in FitResult::status and
// ::message (tier 2). No output field is ever NaN.

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"
#include "core/marker_set.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"

namespace handfit {

enum class FitMethod { kPaper, kExact, kRefined, kGeneric };
// "paper", "exact", "refined", "generic". FitMethodFromName throws std::invalid_argument
// naming the value and the allowed names.
FitMethod FitMethodFromName(const std::string& name);
std::string FitMethodName(FitMethod method);
inline constexpr std::array<FitMethod, 4> kAllFitMethods = {FitMethod::kPaper, FitMethod::kExact,
                                                            FitMethod::kRefined, FitMethod::kGeneric};

// A prior on the 14 finger parameters for `refined` (docs/fitter.md, "Finger prior"; beyond the
// paper): a mixture of one Gaussian per template pose (sigma_deg on each finger parameter, around
// the template's angles; its wrist is ignored) and a uniform component over the joint limits ("none
// of the templates"). The fit is the MAP of (pose, component) with the marker noise stated as
// marker_noise_mm (per-axis sigma, input units): `refined` as usual is the uniform component's;
// each template's is the least squares with its prior, started there. With clean markers and a
// pose far from every template the uniform component wins and the fit is `refined`'s.
struct FingerPrior {
  std::vector<HandPose> templates;  // at least one; each must satisfy the model's constraints
  std::vector<std::string> names;   // empty, or one per template (for FitResult::message)
  double sigma_deg = 10.0;          // (0, 90]
  double marker_noise_mm = 1.0;     // > 0, finite
  double uniform_weight = 0.5;      // prior probability of the uniform component, [0, 1); the rest split evenly
  void Check() const;               // throws std::invalid_argument naming the value
};

// A Gaussian prior on the whole pose for `refined`: the wrist and the 14 finger parameters (beyond
// the paper). The tracker (fitter/tracker.h) states its prediction from the previous frames this way.
// Its error is (t - t_mean, log(R_mean^T R), finger parameters - their means): translation in input
// units (mm), the rotation as a body-frame rotation vector (rad), fingers (rad), in the reduced order
// (hand/hand_pose.h). The fit is the MAP under this prior and marker noise of marker_noise_mm per
// axis, unless the markers contradict the prior: when the MAP's marker cost exceeds the plain fit's
// by more than gate_chi2 / 2 noise variances, the prior is dropped and the fit is refined's
// (FitResult::pose_prior_rejected).
struct PosePrior {
  HandPose mean;  // finite; must satisfy the model's constraints
  Eigen::Matrix<double, kNumReduced, kNumReduced> information =
      Eigen::Matrix<double, kNumReduced, kNumReduced>::Zero();  // inverse covariance; symmetric, PSD
  double marker_noise_mm = 1.0;  // > 0, finite, input units
  double gate_chi2 = 45.3;       // > 0; the chi-square's 99.9 % point for 20 degrees of freedom
  void Check() const;            // throws std::invalid_argument naming the value
};

struct FitOptions {
  FitMethod method = FitMethod::kExact;
  // Uniform hand scale applied to the fitter's model (HandScale::uniform). nullopt: use the
  // model given to HandFitter as is. Ignored when auto_hand_scale is set.
  std::optional<double> hand_scale;
  // Fit a uniform scale with the pose over every present marker (fitter/hand_scale.h;
  // docs/fitter.md, "Hand size"), then fit with it. A scale outside [0.5, 2] of the model's fails
  // the fit, naming the likely mistake (markers in other units).
  bool auto_hand_scale = false;
  // Wrist coarse grid (§3.2.1): number of samples per axis over phi_x, phi_y in [-pi, pi).
  int wrist_grid_steps = 12;
  // refined / generic: maximum solver iterations (per start).
  int max_solver_iterations = 100;
  // refined: number of starts of the least squares (docs/fitter.md, "Multi-start"). 1: from the
  // `exact` fit only; n > 1: when the fit from `exact` leaves an rms marker residual above
  // refine_retry_rms_mm, also from the n - 1 lowest-cost alternative starts (the exact wrist
  // rolled about the a-b line in 30 deg steps, every finger re-solved by the exact IK); the fit
  // of lowest marker residual is kept. Deterministic.
  int refine_starts = 8;
  double refine_retry_rms_mm = 4.0;
  // Record E(j) (Eq. 20) after every adjustment step (costs one FK per step).
  bool record_error_steps = true;
  // A fingertip the fit misses by more than this (input units, mm), with its finger at a joint
  // limit (or its IK target outside the reachable region), is reported as out of reach: status
  // `clamped`. Below it a miss is the markers' measurement error, not an unreachable tip: the
  // default, 3 mm, is about twice the largest triangulation error of the rendered scenes
  // (docs/vision.md).
  double reach_tolerance_mm = 3.0;
  // refined only: the MAP fit under a prior on the finger angles (FingerPrior). nullopt: none.
  std::optional<FingerPrior> finger_prior;
  // refined only, not with finger_prior: the MAP fit under a prior on the whole pose. nullopt: none.
  std::optional<PosePrior> pose_prior;
  // Throws std::invalid_argument naming the value when an option is out of range.
  void Check() const;
};

// What a fit's status means (docs/fitter.md, "Statuses"; the message says the details):
enum class FitStatus {
  kOk,       // every marker measured and every fingertip reached within reach_tolerance_mm
  kClamped,  // a usable fit, but some fingertip could not be reached (FitResult::tip_clamped, by
             // tip_distance_mm): a hand larger than the model, a marker off its fingertip, a wrong blob
  kPartial,  // some marker had no 3-D point: its finger is guessed or fitted to one view's ray
  kFailed,   // no fit possible (missing wrist/palm/middle marker, degenerate markers); pose is zero
};
std::string FitStatusName(FitStatus status);  // "ok", "clamped", "partial", "failed"

struct FitResult {
  FitStatus status = FitStatus::kFailed;
  std::string message;
  FitMethod method = FitMethod::kExact;
  HandPose pose;            // world (input frame) from wrist + 27 angles; constraints hold exactly
  double hand_scale = 1.0;  // uniform scale used for the fit
  Side hand = Side::kRight;                                   // the side of the fitter's model
  std::array<Eigen::Vector3d, kNumMarkers> fitted_markers{};  // model marker sites, input frame, mm
  std::array<Eigen::Vector3d, kNumKeypoints> keypoints{};     // input frame, mm
  std::array<double, kNumFingers> tip_distance_mm{};           // |fitted tip - measured tip|, 0 if missing
  std::array<bool, kNumFingers> tip_measured{};                // false: that tip marker was missing
  std::array<bool, kNumMarkers> fitted_to_ray{};  // FitWithRays: the marker was fitted to its camera ray
  // The fingertips the fit could not reach (status clamped; tip_distance_mm says by how much), and
  // the fingers no marker informs, whose angles are a default (status partial; the message says which).
  std::array<bool, kNumFingers> tip_clamped{};
  std::array<bool, kNumFingers> finger_guessed{};
  double error_rate = 0.0;                                     // E of Eq. (20) over present tips
  std::vector<double> error_rate_per_step;                     // E(j) after each adjustment step
  std::vector<std::string> step_names;                         // same length: "wrist_coarse", ...
  int iterations = 0;                                          // exact rounds or solver iterations
  bool prior_used = false;    // FitOptions::finger_prior was applied
  int prior_template = -1;    // the MAP component: index into FingerPrior::templates; -1 uniform
  bool pose_prior_used = false;      // FitOptions::pose_prior was given...
  bool pose_prior_rejected = false;  // ...and dropped: the markers contradict it (PosePrior::gate_chi2)
  double pose_prior_chi2 = 0.0;      // the gate's statistic: 2 (marker cost increase) / noise variance
  bool converged = true;                                       // refined/generic: solver converged
  struct PhaseTimes {
    double wrist_us = 0, fingers_us = 0, thumb_us = 0, refine_us = 0, total_us = 0;
  } time;
  // One line: status, method, E, max tip distance, iterations, total time.
  std::string Summary() const;
};

class SolutionFunctions;  // fitter/solution_functions.h

class HandFitter {
 public:
  // Builds the solution functions for `model` once (deterministic least squares fit over the
  // §4.2 grid: a few ms for the default shape, whose coefficients are shipped, a few hundred ms for
  // another shape). The fitter keeps its own copy of the model. A left hand is fitted as the mirror
  // image of the right hand (hand/handedness.h): markers mirrored in, the right hand's fit
  // mirrored out, exactly.
  explicit HandFitter(const HandModel& model);
  ~HandFitter();
  HandFitter(const HandFitter&) = delete;
  HandFitter& operator=(const HandFitter&) = delete;
  HandFitter(HandFitter&&) noexcept;
  HandFitter& operator=(HandFitter&&) noexcept;

  // Fits one marker set. Throws only for invalid options (options.Check()). Thread-safe (const).
  FitResult Fit(const MarkerSet& markers, const FitOptions& options) const;

  const HandModel& model() const;  // as given: a left hand for a left fitter
  const SolutionFunctions& solution_functions() const;
  // The right-handed fitter that a left fitter mirrors to; *this for a right hand.
  const HandFitter& RightHanded() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;             // a right hand's phases
  std::unique_ptr<HandFitter> right_;      // a left hand: the mirrored right hand's fitter
  std::unique_ptr<HandModel> left_model_;  // a left hand: the model as given
  FitResult FitRightHand(const MarkerSet& markers, const FitOptions& options) const;
  double FittedScale(const MarkerSet& markers, const FitOptions& options, std::string* failure) const;
};

// The mirror image of a fit (hand/handedness.h): the pose's wrist, the fitted markers and the
// keypoints mirrored, its side swapped, the rest as it is. Maps a right hand's fit in the mirrored
// world to the left hand's fit, and back.
FitResult MirrorFitResult(FitResult fit);
// A pose prior stated for a left hand, as the mirrored right hand's (and back).
PosePrior MirrorPosePrior(const PosePrior& prior);

// Estimates a uniform hand scale from the markers: the measured wrist-palm (a-b) distance over
// the model's, clamped to [0.5, 2], the only rigid distance in the marker set (docs/fitter.md,
// "Hand size"); nullopt when a or b is missing or not finite.
std::optional<double> EstimateHandScale(const HandModel& model, const MarkerSet& markers);

// The output object of `handfit fit` (docs/fitter.md, "Output"): status, message, method,
// named angles in degrees, the wrist pose (translation mm, rotation deg and matrix), fitted
// markers and keypoints (mm, input frame), tip distances, E, E(j), iterations, times (µs).
Json FitResultToJson(const FitResult& result);

}  // namespace handfit
