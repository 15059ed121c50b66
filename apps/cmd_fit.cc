// handfit fit: fit the hand model to measured markers (one JSON object, or JSON Lines batch).
// handfit solution-functions: regenerate the solution-function coefficients (assets/).

#include <chrono>
#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <new>
#include <optional>
#include <sstream>
#include <string>

#include "apps/commands.h"
#include "apps/fit_options_cli.h"
#include "apps/hand_cli.h"
#include "apps/overlay_cli.h"
#include "core/check.h"
#include "core/input_file.h"
#include "core/json_io.h"
#include "core/marker_set.h"
#include "core/output_file.h"
#include "core/stopwatch.h"
#include "fitter/fitter.h"
#include "fitter/solution_functions.h"
#include "fitter/tracker.h"
#include "hand/hand_model.h"

namespace handfit::cli {
namespace {

struct FitArgs {
  std::string markers_file;
  std::string method = kDefaultMethod;
  std::string hand_scale;  // "model" (as is), a number, "auto", or "" (auto; model with --track)
  HandArgs hand;
  std::string out_file;
  bool batch = false;
  FingerPriorArgs prior;
  bool track = false;  // JSON Lines as consecutive frames, fitted by the tracker (fitter/tracker.h)
  std::string motion_model = MotionModelName(TrackerOptions().model);
  // The chosen model's noise per frame (random walk: the pose's change; constant velocity: the
  // velocity's change); unset: TrackerOptions' defaults for that model.
  std::optional<double> motion_mm, motion_rotation_deg, motion_finger_deg;
  std::optional<int> smooth_lag;  // --track: each frame smoothed over this many later frames
  bool ignore_rays = false;       // fit the points only, leaving the input's one-view rays out
  std::string overlay_dir;        // pictures of each fit on the images handfit detect recorded
};

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// --track: the tracker's options; --marker-noise-mm is its marker noise (required), not a finger prior's.
std::optional<TrackerOptions> TrackerOptionsFromCli(const FitArgs& args, bool batch) {
  if (!args.track) return std::nullopt;
  HANDFIT_CHECK(batch, "fit: --track needs JSON Lines input (one frame per line: .jsonl/.ndjson or --batch)");
  HANDFIT_CHECK(args.prior.source.empty(), "fit: --track and --finger-prior cannot be combined");
  HANDFIT_CHECK(args.prior.marker_noise_mm.has_value(),
                "fit: --track needs --marker-noise-mm (the markers' per-axis sigma, the prior's weight against them)");
  TrackerOptions tracker;
  // One size for the whole track: a size fitted per frame would move the prior and the smoother
  // between frames (README, "Defaults").
  tracker.fit = FitOptionsFromCli("fit", args.method, args.hand_scale.empty() ? "model" : args.hand_scale);
  tracker.marker_noise_mm = *args.prior.marker_noise_mm;
  tracker.model = MotionModelFromName(args.motion_model);
  tracker.SetMotionNoise(args.motion_mm, args.motion_rotation_deg, args.motion_finger_deg);
  tracker.Check();
  return tracker;
}

// The tracker's step: on the points and the one-view rays when there are rays to use.
FitResult TrackObservations(HandTracker& tracker, const MarkerObservations& observations, bool use_rays,
                            TrackedFrame* frame) {
  if (!use_rays || observations.NumRays() == 0) return tracker.Track(observations.points, frame);
  return tracker.Track(observations, frame);
}

// The batch's output lines, in input order, written to the file as they are computed. With a
// smoother, a fitted frame's line waits until the smoother releases it; any other line (a failed
// fit, a bad line) first releases the waiting ones.
class BatchOutput {
 public:
  BatchOutput(const HandModel& model, std::optional<int> lag, const std::string& path) : model_(&model), out_(path) {
    if (lag) smoother_.emplace(model, *lag, /*with_covariance=*/true);
  }
  // `frame`: the tracker's record of a fit that did not fail (with a smoother); `covariance`: the
  // tracker's pose covariance after it. Both null without tracking.
  void Fitted(long line, const FitResult& fit, const MarkerSet& markers, const TrackedFrame* frame,
              const ReducedMatrix* covariance) {
    if (!smoother_ || frame == nullptr) {
      Json record = FitResultToJson(fit);
      if (covariance != nullptr) record["sd"] = PoseSdToJson(*covariance);
      Other(line, record);
      return;
    }
    waiting_.push_back({line, fit, markers});
    Write(smoother_->Add(*frame));
  }
  void Other(long line, Json record) {
    if (smoother_) Write(smoother_->Flush());
    record["line"] = line;
    out_.Write(record.dump() + "\n");
  }
  void Finish() {
    if (smoother_) Write(smoother_->Flush());
    out_.Close();
  }

 private:
  struct Waiting {
    long line;
    FitResult fit;
    MarkerSet markers;
  };
  void Write(const std::vector<FixedLagSmoother::Released>& released) {
    for (const FixedLagSmoother::Released& r : released) {
      const Waiting w = std::move(waiting_.front());
      waiting_.pop_front();
      Json record = FitResultToJson(WithSmoothedPose(*model_, w.fit, r.pose, w.markers));
      record["smoothed"] = {{"later_frames", r.later_frames}};
      record["sd"] = PoseSdToJson(r.pose_covariance);
      record["line"] = w.line;
      out_.Write(record.dump() + "\n");
    }
  }

  const HandModel* model_;
  std::optional<FixedLagSmoother> smoother_;
  std::deque<Waiting> waiting_;
  LineOutput out_;
};

void RunFit(const FitArgs& args) {
  const bool batch = args.batch || EndsWith(args.markers_file, ".jsonl") || EndsWith(args.markers_file, ".ndjson");
  const std::optional<TrackerOptions> tracking = TrackerOptionsFromCli(args, batch);
  const FitOptions options =
      tracking ? tracking->fit
               : FitOptionsFromCli("fit", args.method, DefaultedHandScale(args.hand_scale, args.hand), args.prior);
  HANDFIT_CHECK(!args.out_file.empty(), "fit: give --out FILE");
  HANDFIT_CHECK(!args.smooth_lag || *args.smooth_lag >= 1,
                "fit: --smooth-lag " << *args.smooth_lag << " must be at least 1 (later frames per frame)");
  const HandFitter fitter(HandModelFromCli("fit", args.hand));
  std::optional<HandTracker> tracker;
  if (tracking) tracker.emplace(fitter, *tracking);
  if (!batch) {
    const Json json = ReadJsonFile(args.markers_file);
    const MarkerObservations observations = MarkerObservationsFromJson(json, args.markers_file);
    const FitResult result = FitObservations(fitter, observations, options, !args.ignore_rays);
    WriteJsonFile(args.out_file, FitResultToJson(result));
    MessageStream(args.out_file) << result.Summary() << "\nwrote " << args.out_file << "\n";
    if (!args.overlay_dir.empty()) {
      LineOverlays(args.overlay_dir, "fit.png").Write(0, json, result);
      MessageStream(args.out_file) << "wrote " << (std::filesystem::path(args.overlay_dir) / "fit.png").string()
                                   << "\n";
    }
    HANDFIT_CHECK(result.status != FitStatus::kFailed, "fit failed: " << result.message);
    return;
  }
  CheckInputFile(args.markers_file, "fit: --markers");
  std::ifstream in(args.markers_file);
  HANDFIT_CHECK(in.good(), "fit: cannot read '" << args.markers_file << "'");
  BatchOutput out(fitter.model(), args.smooth_lag, args.out_file);
  std::optional<LineOverlays> overlays;
  if (!args.overlay_dir.empty()) overlays.emplace(args.overlay_dir);
  std::string line;
  long line_no = 0, fitted = 0, errors = 0;
  std::array<long, 4> by_status{};
  const Stopwatch start;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;  // blank lines are skipped
    std::optional<MarkerObservations> observations;
    std::optional<FitResult> result;
    TrackedFrame frame;
    Json json;
    try {
      const std::string context = args.markers_file + " line " + std::to_string(line_no);
      try {
        json = ParseJson(line);
      } catch (const JsonSyntaxError& e) {  // a syntax error, or a number like 1e999
        throw std::invalid_argument(context + ": malformed JSON (" + e.what() + ")");
      }
      observations = MarkerObservationsFromJson(json, context);
      TrackedFrame* record = args.smooth_lag ? &frame : nullptr;
      result = tracker ? TrackObservations(*tracker, *observations, !args.ignore_rays, record)
                       : FitObservations(fitter, *observations, options, !args.ignore_rays);
    } catch (const std::bad_alloc&) {  // the line's memory is given back: the next line may fit
      out.Other(line_no, {{"status", "error"},
                          {"message",
                           "out of memory: this line needs more memory than the "
                           "machine can give"}});
      ++errors;
      if (tracker) tracker->Reset();
      continue;
    } catch (const std::exception& e) {
      out.Other(line_no, {{"status", "error"}, {"message", e.what()}});
      ++errors;
      if (tracker) tracker->Reset();  // a lost frame: the track starts again at the next good one
      continue;
    }
    if (overlays) overlays->Write(line_no, json, *result);  // a line without its images stops the run
    const bool tracked = tracker && result->status != FitStatus::kFailed;
    const ReducedMatrix covariance = tracked ? tracker->PoseCovariance() : ReducedMatrix::Zero();
    out.Fitted(line_no, *result, observations->points, tracked && args.smooth_lag ? &frame : nullptr,
               tracked ? &covariance : nullptr);
    ++by_status[static_cast<int>(result->status)];
    ++fitted;
  }
  out.Finish();
  const double seconds = start.ElapsedS();
  std::ostream& message = MessageStream(args.out_file);
  message << "fitted " << fitted << " marker sets (ok " << by_status[0] << ", clamped " << by_status[1] << ", partial "
          << by_status[2] << ", failed " << by_status[3] << "), " << errors << " bad lines, in " << seconds
          << " s, peak memory " << static_cast<int>(PeakResidentMemoryMb()) << " MB";
  if (args.smooth_lag) message << ", smoothed over up to " << *args.smooth_lag << " later frames";
  message << "\nwrote " << args.out_file << "\n";
}

struct SolutionFunctionArgs {
  std::string out_file;
  double hand_scale = 1.0;
  double grid_step_deg = 1.0;
};

void RunSolutionFunctions(const SolutionFunctionArgs& args) {
  HANDFIT_CHECK(!args.out_file.empty(), "solution-functions: give --out FILE");
  HandScale scale;
  scale.uniform = args.hand_scale;
  const HandModel model(scale);
  const SolutionFunctions functions = SolutionFunctions::Fit(model, args.grid_step_deg);
  const RegressionAccuracy acc = EvaluateRegressionIk(model, functions, args.grid_step_deg);
  Json json = functions.ToJson();
  Json per_finger = Json::object();
  std::cout << "regression IK over the grid: mean abs error " << acc.mean_abs_error_deg << " deg, max "
            << acc.max_abs_error_deg << " deg\n";
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    per_finger[FingerName(f)] = {{"mean_abs_error", acc.finger_mean_deg[i]}, {"max_abs_error", acc.finger_max_deg[i]}};
    std::cout << "  " << FingerName(f) << ": mean " << acc.finger_mean_deg[i] << " deg, max " << acc.finger_max_deg[i]
              << " deg\n";
  }
  json["regression_ik_accuracy_deg"] = {{"mean_abs_error", acc.mean_abs_error_deg},
                                        {"max_abs_error", acc.max_abs_error_deg},
                                        {"per_finger", per_finger}};
  WriteJsonFile(args.out_file, json);
  std::cout << "wrote " << args.out_file << "\n";
}

}  // namespace

void RegisterFitCommand(CLI::App& app) {
  auto args = std::make_shared<FitArgs>();
  CLI::App* cmd = app.add_subcommand("fit", "Fit the 27-DOF hand model to seven measured 3-D markers");
  cmd->add_option("--markers", args->markers_file,
                  "marker file: one {\"units\":\"mm\",\"markers\":{...}[,\"rays\":{...}]} object (handfit detect "
                  "writes one), or JSON Lines (.jsonl/.ndjson or --batch) with one object per line")
      ->required();
  cmd->add_option("--method", args->method, "paper | exact | refined | generic")->capture_default_str();
  cmd->add_option("--hand-scale", args->hand_scale,
                  std::string(kHandScaleHelp) +
                      "; default 'auto', with --track or --hand-model 'model' (one size for the track, the "
                      "hand file's size)");
  AddHandOptions(cmd, &args->hand);
  cmd->add_option("--out", args->out_file, "output JSON (single) or JSON Lines (batch, one result per input line)")
      ->required();
  cmd->add_flag("--batch", args->batch, "read --markers as JSON Lines whatever its extension");
  AddIgnoreRaysFlag(cmd, &args->ignore_rays);
  AddFingerPriorOptions(cmd, &args->prior);
  CLI::Option* track = cmd->add_flag("--track", args->track,
                "refined, JSON Lines: the lines are consecutive frames, each fitted under the previous frames' "
                "estimate as a prior (docs/fitter.md, Tracking); needs --marker-noise-mm");
  cmd->add_option("--motion-model", args->motion_model,
                  "with --track: random-walk (the pose changes by a Gaussian step per frame), constant-velocity "
                  "(the velocity does), or constant-velocity-wrist (the wrist's velocity does, the fingers walk)")
      ->capture_default_str()
      ->needs(track);
  cmd->add_option("--motion-mm", args->motion_mm,
                  "with --track: sd per frame of the wrist translation's change (random walk, default 5) or of its "
                  "velocity's change (with a velocity, default 0.5)")
      ->needs(track);
  cmd->add_option("--motion-rotation-deg", args->motion_rotation_deg,
                  "with --track: the same for the wrist rotation about each body axis (defaults 3 / 0.3)")
      ->needs(track);
  cmd->add_option("--motion-finger-deg", args->motion_finger_deg,
                  "with --track: the same for each finger angle (defaults 5 / 0.5)")
      ->needs(track);
  cmd->add_option("--smooth-lag", args->smooth_lag,
                  "with --track: write each frame smoothed over N later frames (fixed-lag Rauch-Tung-Striebel; "
                  "a frame's line comes N frames late, fewer at the end of a track; a lag at least the input's "
                  "length smooths each track whole)")
      ->needs(track);
  cmd->add_option("--overlay", args->overlay_dir,
                  std::string(kOverlayHelp) +
                      " (the input's lines as handfit detect writes them: their images and "
                      "calibration; with --smooth-lag the frame's filtered fit)");
  cmd->callback([args] { RunFit(*args); });

  auto sargs = std::make_shared<SolutionFunctionArgs>();
  CLI::App* scmd = app.add_subcommand(
      "solution-functions", "Fit the solution functions Eq. (7)-(10) and the reachable region; write them as JSON");
  scmd->add_option("--out", sargs->out_file, "output JSON (the shipped copy is assets/solution_functions.json)")
      ->required();
  scmd->add_option("--hand-scale", sargs->hand_scale, "uniform hand scale")->capture_default_str();
  scmd->add_option("--grid-step-deg", sargs->grid_step_deg, "grid spacing over the Sec. 4.2 ranges")
      ->capture_default_str();
  scmd->callback([sargs] { RunSolutionFunctions(*sargs); });
}

}  // namespace handfit::cli
