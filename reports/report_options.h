#pragma once
// What every experiment of the report shares: the options of the run, the output folder and
// the progress log. The experiments themselves are reports/registry.h.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/stopwatch.h"
#include "hand/hand_model.h"
#include "scenes/marker_noise.h"

namespace handfit {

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
  // The hand every section poses, renders and fits (the hands section draws its own): the default
  // right hand, or a hand file's shape and a side.
  HandShape hand_shape = HandShape::Default();
  Side hand_side = Side::kRight;
  std::string command;  // the command line, for the page
  // Non-empty: run only these sections (ids of reports/registry.h ReportExperiments); the others are shown as
  // "not selected". For iterating on one experiment; a full report leaves it empty.
  std::vector<std::string> only;
  // Non-empty: an earlier report (its folder or metrics.json); the page then opens with the changes
  // since it against the regression bounds in `thresholds_file` (reports/compare.h).
  std::string baseline;
  std::string thresholds_file;
  void Check() const;   // throws std::invalid_argument naming the value
  bool Selected(const std::string& section_id) const;
  int NoiseTrials() const { return noise_trials > 0 ? noise_trials : (quick ? 100 : 1000); }
  int SweepTrials() const { return sweep_trials > 0 ? sweep_trials : (quick ? 30 : 200); }
  int FixedGestureTrials() const { return fixed_gesture_trials > 0 ? fixed_gesture_trials : (quick ? 20 : 1000); }
  int E2eFrames() const { return e2e_frames > 0 ? e2e_frames : (quick ? 12 : 120); }
};

// Progress lines on stderr: "[report   12.3 s] fig13: ...".
class ProgressLog {
 public:
  void Line(const std::string& text) const;
  double ElapsedS() const;

 private:
  Stopwatch clock_;
};

struct ExperimentContext {
  const HandModel& model;
  ReportOptions options;
  const ProgressLog& log;
  std::filesystem::path Dir() const { return options.out_dir; }
  // DIR/data/NAME
  std::filesystem::path DataPath(const std::string& name) const { return options.out_dir / "data" / name; }
};

}  // namespace handfit
