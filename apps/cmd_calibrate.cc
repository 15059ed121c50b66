// handfit calibrate: one subject's hand shape from a sequence of marker frames (fitter/calibration.h).
// handfit hand sample: a plausible adult hand from the shape sampler (hand/hand_shape_sampler.h).

#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "core/check.h"
#include "core/json_io.h"
#include "core/marker_set.h"
#include "fitter/calibration.h"
#include "hand/hand_file.h"
#include "hand/hand_shape_sampler.h"

namespace handfit::cli {
namespace {

struct CalibrateArgs {
  std::string markers_file;
  std::string side = "right";
  double marker_noise_mm = CalibrationOptions().marker_noise_mm;
  int max_iterations = CalibrationOptions().max_iterations;
  double outlier_sd = CalibrationOptions().outlier_sd;
  int flat_frames = 0;
  std::string name;
  std::string out_file;
};

Json CalibrationJson(const CalibrationResult& r, const CalibrateArgs& args, size_t frames) {
  Json dims = Json::object();
  for (const CalibratedDimension& d : r.dimensions) {
    dims[d.name] = {{"sd", d.sd}, {"prior_sd", d.prior_sd}, {"constrained", d.constrained}};
  }
  return {{"source", args.markers_file},
          {"frames", frames},
          {"frames_used", r.frames_used},
          {"marker_noise_mm", args.marker_noise_mm},
          {"outlier_sd", args.outlier_sd},
          {"flat_frames", args.flat_frames},
          {"rms_marker_residual_mm", r.rms_marker_residual_mm},
          {"converged", r.converged},
          {"solver_iterations", r.iterations},
          {"solver_message", r.solver_message},
          {"dimensions", dims},
          {"notes", r.notes}};
}

void PrintSummary(const CalibrationResult& r, const CalibrateArgs& args, size_t frames) {
  std::printf("calibrated the %s hand from %d of %zu frames in %.2f s: %zu dimensions, rms marker residual %.3f mm\n",
              args.side.c_str(), r.frames_used, frames, r.time_s, r.dimensions.size(), r.rms_marker_residual_mm);
  if (r.converged) {
    std::printf("the solver converged in %d iterations\n", r.iterations);
  } else {
    std::fprintf(stderr,
                 "warning: the calibration did not converge: the solver stopped after %d iterations%s (%s); the "
                 "shape written is its last iterate\n",
                 r.iterations, r.stopped_at_iteration_limit ? " at its limit, --max-iterations" : "",
                 r.solver_message.c_str());
  }
  std::printf("%-22s %9s %7s %9s  %s\n", "dimension", "value", "sd", "prior sd", "constrained by the sequence");
  int constrained = 0;
  for (const CalibratedDimension& d : r.dimensions) {
    constrained += d.constrained;
    std::printf("%-22s %9.2f %7.2f %9.2f  %s\n", d.name.c_str(), d.value, d.sd, d.prior_sd,
                d.constrained ? "yes" : "no");
  }
  std::printf(
      "%d of %zu dimensions constrained (sd under half the prior's); the others stay near the population's "
      "given them (docs/hands.md)\n",
      constrained, r.dimensions.size());
  for (const std::string& note : r.notes) std::printf("note: %s\n", note.c_str());
}

void RunCalibrate(const CalibrateArgs& args) {
  CalibrationOptions options;
  options.side = SideFromName(args.side);
  options.marker_noise_mm = args.marker_noise_mm;
  options.max_iterations = args.max_iterations;
  options.outlier_sd = args.outlier_sd;
  options.flat_frames = args.flat_frames;
  options.Check();
  const std::vector<MarkerSet> frames = ReadMarkerSetLines(args.markers_file);
  const CalibrationResult result = CalibrateHandShape(frames, options);
  PrintSummary(result, args, frames.size());
  HandFile file;
  file.name = args.name.empty() ? "calibrated" : args.name;
  file.description = "Calibrated by handfit calibrate from " + args.markers_file;
  file.side = options.side;
  file.shape = result.shape;
  file.calibration = CalibrationJson(result, args, frames.size());
  WriteHandFile(args.out_file, file);
  std::printf("wrote %s\n", args.out_file.c_str());
}

struct SampleArgs {
  uint64_t seed = 1;
  std::string side = "right";
  double female_fraction = HandShapeSamplerOptions().female_fraction;
  std::string out_file;
};

void RunSample(const SampleArgs& args) {
  HandShapeSamplerOptions options;
  options.female_fraction = args.female_fraction;
  Rng rng(args.seed);
  const SampledHand hand = SampleHandShape(rng, options);
  HandFile file;
  file.name = "sampled-" + std::to_string(args.seed);
  file.description =
      StrCat("Drawn by handfit hand sample --seed ", args.seed, ": a ", hand.sex == Sex::kFemale ? "female" : "male",
             " hand, length ", hand.hand_length_mm, " mm, breadth ", hand.hand_breadth_mm, " mm (docs/hands.md)");
  file.side = SideFromName(args.side);
  file.shape = hand.shape;
  WriteHandFile(args.out_file, file);
  std::printf("wrote %s: %s\n", args.out_file.c_str(), file.description.c_str());
}

}  // namespace

void RegisterCalibrateCommands(CLI::App& app) {
  auto args = std::make_shared<CalibrateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate", "Estimate one subject's hand shape from a sequence of marker frames (a range of motion)");
  cmd->add_option("--markers", args->markers_file,
                  "JSON Lines, one marker set per line (the fitter's input form); e.g. from handfit detect --pairs or "
                  "handfit pose --range-of-motion")
      ->required();
  cmd->add_option("--hand", args->side, "right or left")->capture_default_str();
  cmd->add_option("--marker-noise-mm", args->marker_noise_mm,
                  "the markers' per-axis noise sd, mm: weighs them against the population prior, scales the sds")
      ->capture_default_str();
  cmd->add_option("--flat-frames", args->flat_frames,
                  "the first N frames hold the hand flat (as on a table, as pose --range-of-motion starts): their "
                  "finger flexions get a prior N(0, 2 deg), which pins each straight finger's reach (docs/hands.md)")
      ->capture_default_str();
  cmd->add_option("--outlier-sd", args->outlier_sd,
                  "robust weights: a marker this many noise sds from the fitted hand weighs half, one far beyond it "
                  "almost nothing (Cauchy), so that a few misdetected markers do not bend the shape; 0: plain least "
                  "squares")
      ->capture_default_str();
  cmd->add_option("--max-iterations", args->max_iterations,
                  "the solver's iteration limit, a safety net: a calibration that stops there is not converged and "
                  "says so")
      ->capture_default_str();
  cmd->add_option("--name", args->name, "the hand file's name");
  cmd->add_option("--out", args->out_file, "the hand file to write (handfit.hand/1)")->required();
  cmd->callback([args] { RunCalibrate(*args); });

  auto sample = std::make_shared<SampleArgs>();
  CLI::App* hand = app.add_subcommand("hand", "Hand files: draw a plausible adult hand");
  hand->require_subcommand(1);
  CLI::App* scmd = hand->add_subcommand("sample", "Draw a hand shape from the anthropometric sampler (docs/hands.md)");
  scmd->add_option("--seed", sample->seed, "the draw's seed")->capture_default_str();
  scmd->add_option("--hand", sample->side, "the file's side, right or left")->capture_default_str();
  scmd->add_option("--female-fraction", sample->female_fraction, "probability of a female hand, [0, 1]")
      ->capture_default_str();
  scmd->add_option("--out", sample->out_file, "the hand file to write (handfit.hand/1)")->required();
  scmd->callback([sample] { RunSample(*sample); });
}

}  // namespace handfit::cli
