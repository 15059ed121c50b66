#pragma once
// The marker-noise trials of the noise section (Figs. 9-11, paper §3.3): one trial poses the hand,
// disturbs its seven markers, fits and records the errors and the costs; a run is the trials of one
// method at one noise level. Summaries of runs (per gesture, by cost) go into metrics.json.

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "fitter/fitter.h"
#include "reports/html_writer.h"
#include "reports/pose_errors.h"
#include "reports/report_options.h"
#include "reports/stats.h"
#include "scenes/marker_noise.h"
#include "scenes/pose_sampling.h"

namespace handfit {

constexpr double kMaxWristRotationDeg = 30.0;
constexpr std::array<double, 3> kPaperLevelsMm = {2.5, 5.0, 7.5};
constexpr std::array<const char*, 3> kWristNames = {"phi_x", "phi_y", "phi_z"};
constexpr std::array<const char*, 4> kLittleNames = {"little_mcp_abd", "little_mcp_flex", "little_pip", "little_dip"};

// One trial: the errors of the fit and what conditions the wrist roll (the rotation about the
// line through the wrist marker a and the palm marker b, which the middle tip alone fixes).
struct TrialRecord {
  int gesture = 0;  // index into GestureNames(); -1: a uniformly random pose
  PoseErrors errors;
  double roll_deg = 0;         // |wrist rotation error about the true a-b line|
  double tilt_deg = 0;         // |wrist rotation error about the two axes normal to it|
  double lever_mm = 0;         // distance of the true middle tip marker from the true a-b line
  double middle_flex_deg = 0;  // middle mcp_flex + pip + dip of the truth
  // Smallest height of the true triangle (a, b, middle tip): the plane of the three markers fixes the
  // roll, and a marker's noise tilts that plane by about noise / (its height over the opposite side).
  double triangle_height_mm = 0;
  // The fit's costs and the truth's against the same noisy markers: the marker residual of
  // `refined` / `generic` (0.5 * sum of squared marker distances over the seven markers, mm^2) and
  // E of Eq. (20) (the tips), the cost of `paper` / `exact`.
  bool fit_failed = false;  // FitStatus::kFailed: no pose, no costs
  double fit_residual_mm2 = 0, truth_residual_mm2 = 0;
  double fit_e = 0, truth_e = 0;
  // The local minimum of the marker residual reached from the true pose (the refined least
  // squares started at the truth), when computed: its cost and errors.
  bool has_truth_basin = false;
  double truth_basin_residual_mm2 = 0;
  PoseErrors truth_basin_errors;
  // The oracle fits, when computed (ExtraFits::given_half): the least squares from the truth with the
  // 14 true finger angles given (only the wrist fitted), and with the true wrist given (only the
  // fingers fitted). Each has more information than any fitter of these markers.
  bool has_given_half = false;
  PoseErrors fingers_given_errors, wrist_given_errors;
};

struct LevelRun {
  double level_mm = 0;
  std::vector<PoseErrors> errors;
  std::vector<TrialRecord> trials;
  int failed = 0;  // FitStatus::kFailed
  double mean_total_us = 0;
};

struct TrialPose {
  HandPose pose;
  int gesture = 0;
};
// The pose of trial i; may draw from the trial's Rng (before the marker noise is drawn).
using PoseOfTrial = std::function<TrialPose(int, Rng&)>;

// A trial is an optimiser failure for a cost when the truth explains the noisy markers better than
// the fit (a lower cost existed and the fitter did not find it); otherwise the error is intrinsic to
// that cost: a fitter that minimises it cannot do better without a prior. Relative margin 1e-9.
enum class Cost { kResidual, kE };
bool OptimiserFailure(const TrialRecord& r, Cost cost);
// The method's own cost: what its fit minimises.
Cost OwnCost(FitMethod method);

// Trial i of level L uses the same pose and noise for every method (paired comparison).
// Markers not in `noisy` keep their true position (the noise is drawn for all seven, so the noisy ones
// get the same noise as in a run with every marker noisy).
using MarkerMask = std::array<bool, kNumMarkers>;
constexpr MarkerMask kAllMarkersNoisy = {true, true, true, true, true, true, true};

// Least squares beside the method's fit, from the true pose: all 20 parameters (truth_basin,
// TrialRecord::truth_basin_*), and the two oracles with half of the truth given (given_half).
struct ExtraFits {
  bool truth_basin = false;
  bool given_half = false;
};

// The trials of `options` at `level_mm`: trial i draws its pose (`pose_of`) and noise from stream
// `stream` of the seed; markers outside `noisy` keep their true position.
LevelRun RunTrials(const ExperimentContext& ctx, const HandFitter& fitter, const FitOptions& options, double level_mm,
                   int trials, uint64_t stream, const PoseOfTrial& pose_of, const MarkerMask& noisy = kAllMarkersNoisy,
                   const ExtraFits& extra = {});
// Trial i of the RunTrials call with the same arguments again, with what it fitted: for the page's
// 3-D view of a chosen trial (the runs keep errors, not poses).
struct TrialReplay {
  HandPose truth;
  MarkerSet markers;  // what the fitter was given
  FitResult fit;
};
TrialReplay ReplayTrial(const ExperimentContext& ctx, const HandFitter& fitter, const FitOptions& options,
                        double level_mm, uint64_t stream, const PoseOfTrial& pose_of, int i,
                        const MarkerMask& noisy = kAllMarkersNoisy);
// The index of the run's worst trial by `error` (a failed fit is worse than any); -1 for no trials.
int WorstTrial(const LevelRun& run, const std::function<double(const PoseErrors&)>& error);

// The mixed protocol: trial i poses gesture i mod 9 with the wrist rotated uniformly within +-30 deg.
PoseOfTrial MixedPoseOf(const ExperimentContext& ctx, const std::vector<HandPose>& gestures);
LevelRun RunLevel(const ExperimentContext& ctx, const HandFitter& fitter, const FitOptions& options, double level_mm,
                  int trials, uint64_t stream, const std::vector<HandPose>& gestures, const ExtraFits& extra = {});

std::vector<double> Column(const LevelRun& run, const std::function<double(const PoseErrors&)>& get);
// "uniform, +-7.5 mm per axis" and the like, for captions.
std::string NoiseReadingText(NoiseDistribution distribution, double level_mm);
// The share of `values` below `bound` (0 for none).
double Share(const std::vector<double>& values, double bound);

// The trials of one gesture (g < 0: all) of a run, summarised.
struct GestureSummary {
  int trials = 0;
  std::array<SummaryStats, 3> phi;
  SummaryStats wrist_max, little_max, roll, tilt;
  std::array<SummaryStats, 4> little;  // abd, mcp flex, pip, dip
};
GestureSummary SummarizeTrials(const std::vector<const TrialRecord*>& records);
GestureSummary SummarizeGesture(const LevelRun& run, int g);
Json GestureSummaryToJson(const GestureSummary& g);

// The optimiser-failure / intrinsic split of some trials (OptimiserFailure) for the method's own
// cost, with the errors over all trials, over the intrinsic ones and over the failures.
struct CostSplit {
  int trials = 0, failures = 0, residual_failures = 0, e_failures = 0;
  SummaryStats wrist_all, little_all, wrist_intrinsic, little_intrinsic, wrist_failures, little_failures;
  // Marker-residual methods: trials whose local minimum reached from the truth costs less than the fit
  // (a better minimum near the truth was missed), and the errors of the lower-cost of the two.
  bool has_truth_basin = false;
  int basin_failures = 0;
  SummaryStats wrist_lowest, little_lowest;
};
CostSplit SplitByCost(const std::vector<const TrialRecord*>& records, FitMethod method);
Json CostSplitToJson(const CostSplit& c, FitMethod method);

// What sets the maxima of refined at 7.5 mm (reports/exp_noise_maxima.cc): `mixed_run` and
// `fixed_runs` are refined's 7.5 mm runs of both protocols, `rest` the first gesture's fixed pose
// (for the a-b distance). Records at /maxima/refined/L7.5mm/ and d->page["maxima"]; needs
// d->page["gestures"].
struct ExperimentData;
struct MethodVariant;
void ComputeNoiseMaxima(const ExperimentContext& ctx, const HandFitter& fitter, const MethodVariant& refined,
                        const LevelRun& mixed_run, const std::vector<LevelRun>& fixed_runs, const HandPose& rest,
                        ExperimentData* d);

// The noise section's page pieces (reports/exp_noise_tables.cc), from ComputeNoise's data.
HtmlTable NoiseGivenHalfTable(const Json& metrics);
// The reading of NoiseGivenHalfTable at 7.5 mm; empty when it did not run.
std::string NoiseGivenHalfParagraph(const Json& metrics);
HtmlTable NoiseReadingsTable(const ExperimentContext& ctx, const Json& metrics);
std::vector<HtmlTable> NoiseGestureTables(const ExperimentData& d);  // literal, mixed, 2.5 and 5 mm
std::vector<HtmlTable> NoiseMaximaTables(const ExperimentData& d);   // lever arm, worst trials, attribution
std::vector<std::string> NoiseParagraphs(const ExperimentData& d);

}  // namespace handfit
