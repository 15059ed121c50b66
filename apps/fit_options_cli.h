#pragma once
// What `handfit fit` and `handfit track` share: the fitter options (--method, --hand-scale and the
// finger prior: --finger-prior, --prior-sigma-deg, --marker-noise-mm) and the fit of one frame's
// observations, with the one-view rays or without (--ignore-rays).

#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/check.h"
#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "hand/pose_io.h"

namespace handfit::cli {

struct FingerPriorArgs {
  std::string source;  // "" (none), "gestures", or a folder of handfit.pose/1 files
  double sigma_deg = 10.0;
  std::optional<double> marker_noise_mm;
};

inline void AddFingerPriorOptions(CLI::App* cmd, FingerPriorArgs* args) {
  cmd->add_option("--finger-prior", args->source,
                  "refined only: MAP fit with a prior on the finger angles around template poses: 'gestures' (the "
                  "nine of assets/gestures/) or a folder of handfit.pose/1 JSON files (docs/fitter.md, Finger prior)");
  cmd->add_option("--prior-sigma-deg", args->sigma_deg, "the prior's sigma per finger angle, deg")
      ->capture_default_str();
  cmd->add_option("--marker-noise-mm", args->marker_noise_mm,
                  "with --finger-prior (fit: or --track): the markers' noise, per-axis standard deviation in mm "
                  "(required)");
}

// The templates of --finger-prior: the gestures, or every *.json of a folder (sorted by name).
inline FingerPrior FingerPriorFromCli(const std::string& command, const FingerPriorArgs& args) {
  const HandModel model;
  FingerPrior prior;
  if (args.source == "gestures") {
    for (const std::string& name : GestureNames()) {
      prior.templates.push_back(LoadGesture(model, name));
      prior.names.push_back(name);
    }
  } else {
    HANDFIT_CHECK(std::filesystem::is_directory(args.source),
                  command << ": --finger-prior '" << args.source << "' is neither 'gestures' nor a folder");
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(args.source)) {
      if (e.path().extension() == ".json") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    HANDFIT_CHECK(!files.empty(), command << ": --finger-prior folder '" << args.source << "' has no .json pose files");
    for (const auto& f : files) {
      prior.templates.push_back(LoadPoseFile(model, f.string()));
      prior.names.push_back(f.stem().string());
    }
  }
  HANDFIT_CHECK(args.marker_noise_mm.has_value(),
                command << ": --finger-prior needs --marker-noise-mm (the prior's weight against the markers)");
  prior.marker_noise_mm = *args.marker_noise_mm;
  prior.sigma_deg = args.sigma_deg;
  return prior;
}

// The defaults of fit, track and fit --track: the most accurate method the report measures
// (refined: finger mean 1.3 deg against exact's 8.6 deg end to end) and the hand's size fitted to the
// markers unless a hand file gives the hand's own (README, "Defaults"; DefaultedHandScale in
// apps/hand_cli.h).
inline constexpr const char* kDefaultMethod = "refined";
inline constexpr const char* kHandScaleHelp =
    "the hand's uniform scale: 'auto' (fitted to the markers), 'model' (the model's own size) or a number S in "
    "[0.5, 2]";

// `hand_scale` is "model" or "" (the model as is), a number, or "auto". Throws
// std::invalid_argument, prefixed with `command`, for an unknown method, a scale that is none of
// these, or a bad prior.
inline FitOptions FitOptionsFromCli(const std::string& command, const std::string& method,
                                    const std::string& hand_scale, const FingerPriorArgs& prior = {}) {
  FitOptions options;
  options.method = FitMethodFromName(method);
  if (hand_scale == "auto") {
    options.auto_hand_scale = true;
  } else if (!hand_scale.empty() && hand_scale != "model") {
    size_t used = 0;
    double s = 0.0;
    try {
      s = std::stod(hand_scale, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    HANDFIT_CHECK(used == hand_scale.size() && std::isfinite(s),
                  command << ": --hand-scale " << Quoted(hand_scale) << " is neither a number, 'auto' nor 'model'");
    options.hand_scale = s;
  }
  if (!prior.source.empty()) {
    options.finger_prior = FingerPriorFromCli(command, prior);
  } else {
    HANDFIT_CHECK(!prior.marker_noise_mm.has_value(),
                  command << ": --marker-noise-mm is only used with --finger-prior");
  }
  options.Check();
  return options;
}

inline void AddIgnoreRaysFlag(CLI::App* cmd, bool* ignore_rays) {
  cmd->add_flag("--ignore-rays", *ignore_rays,
                "fit the triangulated markers only, as the paper does: leave out the camera rays of markers seen "
                "in one view (the input's \"rays\"; docs/fitter.md, Markers seen in one view)");
}

// One frame: the library's FitObservations (fitter/ray_refine.h) with the one-view rays, or
// HandFitter::Fit on the points alone (--ignore-rays).
inline FitResult FitObservations(const HandFitter& fitter, const MarkerObservations& observations,
                                 const FitOptions& options, bool use_rays) {
  if (!use_rays) return fitter.Fit(observations.points, options);
  return handfit::FitObservations(fitter, observations, options);
}

}  // namespace handfit::cli
