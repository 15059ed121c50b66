#pragma once
// The report's experiments on markers (docs/reports.md lists what each one reproduces and how);
// reports/registry.h says how they are run and how one is added, reports/e2e_experiments.h has
// the end-to-end ones.

#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "fitter/fitter.h"
#include "fitter/tracker.h"
#include "gestures/gesture_classifier.h"
#include "reports/metrics.h"
#include "reports/pose_errors.h"
#include "reports/registry.h"
#include "reports/report_options.h"
#include "reports/targets.h"
#include "scenes/marker_noise.h"
#include "scenes/pose_sampling.h"

namespace handfit {

// A method row of the marker-noise sections (noise, gestures): its name (metrics key and label) and
// its fit options.
struct MethodVariant {
  std::string name;
  FitOptions options;
  // refined without a prior: the method the noise section's oracles and analyses run beside.
  bool PlainRefined() const { return options.method == FitMethod::kRefined && !options.finger_prior; }
  // The options for one noise level: a finger prior states the level's per-axis sigma
  // (NoiseSigmaMm), at least 0.1 mm (a sigma must be > 0; level 0 is the sweep's noise-free one).
  FitOptions At(NoiseDistribution distribution, double level_mm) const;
};

// The four methods, then kGesturePriorVariant: refined with `templates` as its finger prior
// (docs/fitter.md, "Finger prior"; beyond the paper), sigma 10 deg (a round number, not tuned on
// the report's errors; docs/reports.md has the sensitivity), uniform weight 0.5. Its trials are the
// templates in the noise section, so an upper bound on what such a prior gives.
inline const std::string kGesturePriorVariant = "refined_gesture_prior";
std::vector<MethodVariant> MethodVariants(const std::vector<HandPose>& templates,
                                          const std::vector<std::string>& names);

// Fig. 3 (solution functions against their samples), Fig. 12 (reachable (r, eta) region and its
// polynomial bounds), Fig. 13 (closed-form IK error per finger over the §4.2 grid, Eq. 19,
// regression against exact). Model-only: no markers are involved.
ExperimentData ComputeSolutionFunctions(const ExperimentInputs& in);
ReportSection PresentSolutionFunctions(const ExperimentInputs& in, const ExperimentData& data);
ExperimentData ComputeReachableRegion(const ExperimentInputs& in);
ReportSection PresentReachableRegion(const ExperimentInputs& in, const ExperimentData& data);
ExperimentData ComputeIkAccuracy(const ExperimentInputs& in);
ReportSection PresentIkAccuracy(const ExperimentInputs& in, const ExperimentData& data);

// Figs. 9-11: wrist angle and little-finger joint errors under marker noise (uniform per axis,
// 2.5 / 5 / 7.5 mm, plus a 0-10 mm sweep), every method, on markers (the paper's protocol).
ExperimentData ComputeNoise(const ExperimentInputs& in);
ReportSection PresentNoise(const ExperimentInputs& in, const ExperimentData& data);

// Hands that are not the model (beyond the paper): sampled hands, right and left, fitted with the
// default hand, a fitted scale, a calibrated shape and the true shape; markers and end to end.
ExperimentData ComputeHands(const ExperimentInputs& in);
ReportSection PresentHands(const ExperimentInputs& in, const ExperimentData& data);

// Fig. 15: E(j) per adjustment step for every gesture (markers), every phase-based method.
ExperimentData ComputeErrorRate(const ExperimentInputs& in);
ReportSection PresentErrorRate(const ExperimentInputs& in, const ExperimentData& data);

// The nine gestures' noise-free markers under random rigid motions, per method (frame independence),
// and the paper's alignment measure at the true and the found wrist (where its wrist fails).
ExperimentData ComputeRotations(const ExperimentInputs& in);
ReportSection PresentRotations(const ExperimentInputs& in, const ExperimentData& data);

// Timing per phase and in total per method (markers), beside the paper's 12 s and Lee & Kunii's 45 min.
ExperimentData ComputeTiming(const ExperimentInputs& in);
ReportSection PresentTiming(const ExperimentInputs& in, const ExperimentData& data);

// Gesture recognition on markers: each gesture with jittered angles and random wrist rotation,
// plus random "none" poses, fitted and classified; a confusion matrix per noise level and method.
ExperimentData ComputeGestureRecognition(const ExperimentInputs& in);
ReportSection PresentGestureRecognition(const ExperimentInputs& in, const ExperimentData& data);

// Tracking over frames (beyond the paper): smooth motion sequences (SampleMotionSequence) with fresh
// marker noise per frame at 2.5 / 5 / 7.5 mm, refined per frame against the tracker (fitter/tracker.h).
ExperimentData ComputeTracking(const ExperimentInputs& in);
ReportSection PresentTracking(const ExperimentInputs& in, const ExperimentData& data);
// The trackers of the tracking sections, each with its metrics name ("tracked", "tracked_constant_velocity",
// "tracked_constant_velocity_wrist"): refined, the three motion models with TrackerOptions' defaults,
// and `marker_noise_mm` as the stated marker noise.
struct TrackerVariant {
  std::string name;
  TrackerOptions options;
};
std::vector<TrackerVariant> ReportTrackers(double marker_noise_mm);

// The smoothed rows of the tracking sections: a tracker of ReportTrackers (its index) whose frames
// are smoothed (FixedLagSmoother) over `lag` later frames, or kWholeSequence.
inline constexpr int kWholeSequence = std::numeric_limits<int>::max();
struct SmoothedVariant {
  std::string name;  // "tracked_lag_5", "tracked_smoothed", "<tracker>_smoothed"
  size_t tracker;
  int lag;
};
const std::vector<SmoothedVariant>& ReportSmoothers();

// One tracker's run over a sequence, as the smoother needs it: per frame the smoother's record (none
// when the fit failed), the fitted pose and the time of Track.
struct TrackedRun {
  std::vector<std::optional<TrackedFrame>> frames;
  std::vector<HandPose> fitted;
  std::vector<double> us;
  void Add(const FitResult& fit, const TrackedFrame& frame, double track_us);
};
// The run's frames smoothed over `lag` later frames, one pose per frame (a failed fit keeps its pose).
std::vector<HandPose> Smooth(const HandModel& model, const TrackedRun& run, int lag);

}  // namespace handfit
