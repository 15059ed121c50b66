#pragma once
// What every experiment of the report shares: the options of the run, the output folder, the
// progress log, seeded sampling of test poses and marker noise, and angle errors.
//
// Each experiment is a function `ReportSection RunX(const ExperimentContext&)` that writes its
// data files and PNGs into the report folder and returns its section of index.html, with
// every number of its tables also in ReportSection::metrics (written to metrics.json).

#include <array>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/marker_set.h"
#include "core/rng.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"
#include "hand/kinematics.h"
#include "reports/html_writer.h"

namespace handfit {

// How a marker's noise "within the range" L (§3.3) is drawn; the paper does not say which it
// means (docs/reports.md, "Readings of the noise"):
//   kUniformCube      uniform in [-L, +L] on each of x, y, z (the default; Fig. 9's cube);
//   kUniformHalfCube  uniform in [-L/2, +L/2]: the range read as the cube's full width;
//   kUniformBall      uniform in the ball of radius L: the displacement at most L;
//   kGaussian         normal with sigma = L on each axis.
enum class NoiseDistribution { kUniformCube, kUniformHalfCube, kUniformBall, kGaussian };
inline constexpr std::array<NoiseDistribution, 4> kAllNoiseDistributions = {
    NoiseDistribution::kUniformCube, NoiseDistribution::kUniformHalfCube, NoiseDistribution::kUniformBall,
    NoiseDistribution::kGaussian};
// "cube", "half-cube", "ball", "gaussian". FromName throws std::invalid_argument naming the value
// and the allowed names.
std::string NoiseDistributionName(NoiseDistribution distribution);
NoiseDistribution NoiseDistributionFromName(const std::string& name);

struct ReportOptions {
  std::filesystem::path out_dir = "report";
  bool quick = false;  // fewer trials, same code (CI)
  uint64_t seed = 1;
  // Noise-protocol trials per noise level of Figs. 10-11 (the headline levels 2.5, 5, 7.5 mm)
  // and per level of the 0-10 mm sweep; 0 = the mode's default (full 1000 / 200, quick 100 / 30).
  int noise_trials = 0;
  int sweep_trials = 0;
  // The literal protocol of §3.3 ("an arbitrary gesture"): trials per gesture and per noise level
  // with one fixed pose (each of the nine gestures as its own run); 0 = full 1000, quick 20.
  int fixed_gesture_trials = 0;
  // End-to-end rendered frames for the accuracy / attribution experiment (full 120, quick 12).
  int e2e_frames = 0;
  // The reading of the paper's marker noise used by every marker-noise draw of the report (the
  // noise, fig15 and gestures sections). The noise section also compares all four at 7.5 mm.
  NoiseDistribution marker_noise = NoiseDistribution::kUniformCube;
  std::string command;  // the command line, for the page
  // Non-empty: run only these sections (ids of kReportSectionIds); the others are shown as
  // "not selected". For iterating on one experiment; a full report leaves it empty.
  std::vector<std::string> only;
  void Check() const;   // throws std::invalid_argument naming the value
  bool Selected(const std::string& section_id) const;
  int NoiseTrials() const { return noise_trials > 0 ? noise_trials : (quick ? 100 : 1000); }
  int SweepTrials() const { return sweep_trials > 0 ? sweep_trials : (quick ? 30 : 200); }
  int FixedGestureTrials() const { return fixed_gesture_trials > 0 ? fixed_gesture_trials : (quick ? 20 : 1000); }
  int E2eFrames() const { return e2e_frames > 0 ? e2e_frames : (quick ? 12 : 120); }
};

// Every experiment section id, in page order (the "targets" section is always written).
inline const std::vector<std::string> kReportSectionIds = {"fig3",   "fig12",  "fig13",        "noise",
                                                           "fig15",  "timing", "gestures",     "tracking", "fig14",
                                                           "e2e_accuracy", "e2e_gestures", "e2e_tracking", "e2e_speed"};

// Progress lines on stderr: "[report   12.3 s] fig13: ...".
class ProgressLog {
 public:
  ProgressLog();
  void Line(const std::string& text) const;
  double ElapsedS() const;

 private:
  std::chrono::steady_clock::time_point start_;
};

struct ExperimentContext {
  const HandModel& model;
  ReportOptions options;
  const ProgressLog& log;
  std::filesystem::path Dir() const { return options.out_dir; }
  // DIR/data/NAME
  std::filesystem::path DataPath(const std::string& name) const { return options.out_dir / "data" / name; }
};

// A test pose of the noise protocol: every finger parameter uniform within the model's limits
// (SampleFingerPose) and the wrist rotated by phi_x, phi_y, phi_z each uniform in
// [-max_wrist_rotation, +max_wrist_rotation], at the origin. Seeded.
HandPose SampleTestPose(const HandModel& model, Rng& rng, double max_wrist_rotation_rad);

// The seven marker sites of `pose` (hand/kinematics.h MarkerSites).
MarkerSet MarkersOf(const HandModel& model, const HandPose& pose);

// The per-axis standard deviation of a reading at `level_mm`: L/sqrt(3) (cube), L/(2 sqrt(3))
// (half-cube), L/sqrt(5) (ball), L (gaussian).
double NoiseSigmaMm(NoiseDistribution distribution, double level_mm);

// Adds noise of the given reading and level to every present marker (independent per marker).
MarkerSet PerturbMarkers(const MarkerSet& markers, double level_mm, NoiseDistribution distribution, Rng& rng);

// Wraps an angle difference into (-pi, pi].
double WrapAngle(double rad);

// Absolute errors of a fit, degrees: wrist (phi_x, phi_y, phi_z) as Euler differences and the
// geodesic angle of R_truth^T R_fit; little finger (mcp_abd, mcp_flex, pip, dip); all 21 finger
// angles (mean and max).
struct PoseErrors {
  std::array<double, 3> wrist_deg{};
  std::array<double, 3> wrist_signed_deg{};  // fit - truth, wrapped
  double wrist_geodesic_deg = 0.0;
  std::array<double, 4> little_deg{};
  std::array<double, 4> little_signed_deg{};
  double finger_mean_deg = 0.0;
  double finger_max_deg = 0.0;
  double WristMaxDeg() const;
  double LittleMaxDeg() const;
};
// `truth` and `fit` must be in the same world frame. For frames that differ by a rigid
// transform, pass `fit_world_from_truth_world` (fit frame from truth frame).
PoseErrors ComparePoses(const HandPose& truth, const HandPose& fit,
                        const Eigen::Isometry3d& fit_world_from_truth_world = Eigen::Isometry3d::Identity());

// A constrained pose near `base`: each of the 14 independent finger angles moved by a uniform
// offset in [-jitter, +jitter] and clamped to the limits; the wrist rotated by phi_x, phi_y,
// phi_z each uniform in [-max_wrist_rotation, +max_wrist_rotation]. Seeded.
HandPose JitterPose(const HandModel& model, const HandPose& base, double jitter_rad, double max_wrist_rotation_rad,
                    Rng& rng);

// How a motion sequence goes from key pose to key pose:
//   kEasedKeys: eased, (1 - cos(pi u)) / 2, so the hand stops at every key;
//   kSplineKeys: a uniform Catmull-Rom spline through the keys (Euler angles included, fingers
//     clamped to their limits): the hand never stops and its velocity is continuous;
//   kGestureHolds: the keys' fingers are the nine gestures (random order, never the same twice
//     running), each key is held still for hold_frames, then eased to the next (a signer's motion).
enum class MotionKind { kEasedKeys, kSplineKeys, kGestureHolds };
std::string MotionKindName(MotionKind kind);  // "eased_keys", "spline_keys", "gesture_holds"

// A smooth motion of `frames` frames (the tracking section): key poses every `frames_per_key` frames,
// each a SampleTestPose (wrist rotation within +-max_wrist_rotation per Euler angle) moved to a
// translation uniform in the cube +-max_translation_mm, joined as `kind` says (kEasedKeys: the 14
// finger parameters and the translation eased, the rotation slerped with the same easing). Seeded.
struct MotionSequenceSpec {
  int frames = 60;
  int frames_per_key = 30;
  double max_wrist_rotation_rad = 0.5236;  // 30 deg, as the noise protocol
  double max_translation_mm = 50.0;
  MotionKind kind = MotionKind::kEasedKeys;
  int hold_frames = 10;  // kGestureHolds: still frames at each key, < frames_per_key
};
std::vector<HandPose> SampleMotionSequence(const HandModel& model, const MotionSequenceSpec& spec, Rng& rng);

// Short noise-level key for metrics.json ("L7.5mm"; a bare number would become an array index).
std::string LevelKey(double level_mm);

// A number formatted for a table and recorded in `metrics` at the JSON pointer `key`
// ("/noise/exact/7.5/wrist_max_deg"): the table and metrics.json cannot disagree.
std::string Record(Json& metrics, const std::string& key, double value, int digits);
// A table cell "median / p95 / max" with two decimals.
struct SummaryStats;  // reports/stats.h
std::string MedianP95Max(const SummaryStats& st);
// The summary statistics of `values` recorded at `key` (reports/stats.h SummaryToJson), and their
// MedianP95Max cell.
std::string RecordStats(Json& metrics, const std::string& key, const std::vector<double>& values);

}  // namespace handfit
