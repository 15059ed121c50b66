// handfit detect: find the seven coloured markers in a stereo pair (or a list of pairs) and
// triangulate them.
// handfit track: detect, triangulate and fit the hand model in one call.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "apps/fit_options_cli.h"
#include "apps/hand_cli.h"
#include "apps/overlay_cli.h"
#include "core/check.h"
#include "core/input_file.h"
#include "core/json_io.h"
#include "core/palette.h"
#include "fitter/fitter.h"
#include "hand/hand_model.h"
#include "vision/calibration_io.h"
#include "vision/image_io.h"
#include "vision/input_checks.h"
#include "vision/stereo_markers.h"

namespace handfit::cli {
namespace {

struct DetectArgs {
  std::string left_file;
  std::string right_file;
  std::string pairs_file;  // detect only: a list of pairs instead of --left / --right
  std::string calib_file;
  std::string palette_file;
  std::string out_file;
  std::string overlay_dir;  // --overlay: pictures of each detection (and fit)
  double marker_radius_mm = StereoMatchOptions().marker_radius_mm;
  double max_epipolar_px = StereoMatchOptions().max_epipolar_distance_px;
  // track only
  std::string method = kDefaultMethod;
  std::string hand_scale;  // "" : auto, or model with --hand-model
  HandArgs hand;
  FingerPriorArgs prior;
  bool ignore_rays = false;
};

// `one_pair_required`: --left and --right are required (track); detect may take --pairs instead.
void AddDetectOptions(CLI::App* cmd, DetectArgs* args, bool one_pair_required) {
  CLI::Option* left = cmd->add_option("--left", args->left_file, "left (camera 1) image: PNG, JPEG, ...");
  CLI::Option* right = cmd->add_option("--right", args->right_file, "right (camera 2) image");
  if (one_pair_required) {
    left->required();
    right->required();
  }
  cmd->add_option("--calib", args->calib_file,
                  "stereo calibration, OpenCV FileStorage YAML/JSON with cv::stereoCalibrate names (T in mm)")
      ->required();
  cmd->add_option("--palette", args->palette_file, "marker palette JSON (default: assets/markers.json)");
  cmd->add_option("--marker-radius-mm", args->marker_radius_mm,
                  "physical marker radius used to check blob sizes (0 disables the check)")
      ->capture_default_str();
  cmd->add_option("--max-epipolar-px", args->max_epipolar_px, "largest accepted epipolar distance, pixels")
      ->capture_default_str();
  cmd->add_option("--overlay", args->overlay_dir, kOverlayHelp);
}

// One pair's detection and what the checks of the inputs found (vision/input_checks.h): notes that
// do not stop the run. The mistakes that leave nothing to measure (grey images, no marker colour
// at all; a calibration in metres is refused when it is read) throw instead.
struct Measured {
  StereoMarkers markers;
  std::vector<std::string> hints;
  std::string left_file, right_file, calib_file;
  ImageRgb8 left, right;  // for the pictures
};

// An image's format checks: a grey image throws, a 16-bit one adds a note.
void CheckImageFormat(const std::string& file, const ImageRgb8& image, const ImageFileFormat& format,
                      std::vector<std::string>* hints) {
  const std::string what = StrCat("'", file, "'");
  if (const auto grey = GreyImageProblem(image, format, what)) throw std::invalid_argument(*grey);
  if (const auto note = SixteenBitNote(format, what)) hints->push_back(*note);
}

// What every pair of a run shares: the calibration, the detector and the matching options.
struct Measurer {
  explicit Measurer(const DetectArgs& args)
      : calib_file(args.calib_file),
        calibration(ReadStereoCalibration(args.calib_file)),
        detector(args.palette_file.empty() ? DefaultPalette() : LoadPalette(args.palette_file)) {
    options.marker_radius_mm = args.marker_radius_mm;
    options.max_epipolar_distance_px = args.max_epipolar_px;
  }
  Measured operator()(const std::string& left_file, const std::string& right_file) const {
    Measured out;
    out.left_file = left_file;
    out.right_file = right_file;
    out.calib_file = calib_file;
    ImageFileFormat left_format, right_format;
    out.left = ReadImageRgb(left_file, &left_format);
    out.right = ReadImageRgb(right_file, &right_format);
    const ImageRgb8& left = out.left;
    const ImageRgb8& right = out.right;
    CheckImageSizesMatch(calibration, {left.width, left.height}, {right.width, right.height},
                         StrCat("'", left_file, "' and '", right_file, "' with '", calib_file, "'"));
    CheckImageFormat(left_file, left, left_format, &out.hints);
    CheckImageFormat(right_file, right, right_format, &out.hints);
    out.markers = DetectStereoMarkers(left, right, calibration, detector, options);
    if (const auto none = NoMarkerColourProblem(out.markers, left, detector)) {
      std::string notes;
      for (const std::string& hint : out.hints) notes += "\n" + hint;
      throw std::runtime_error(StrCat("'", left_file, "' and '", right_file, "': ", *none, notes));
    }
    if (const auto swapped = SwappedViewsProblem(out.markers, calibration, options)) out.hints.push_back(*swapped);
    return out;
  }

  std::string calib_file;
  StereoCalibration calibration;
  MarkerDetector detector;
  StereoMatchOptions options;
};

// The detection's JSON with the hints, when there are any, and the files it came from (what
// fit --overlay draws on).
Json MeasuredToJson(const Measured& measured) {
  Json json = StereoMarkersToJson(measured.markers);
  if (!measured.hints.empty()) json["hints"] = measured.hints;
  const auto absolute = [](const std::string& file) { return std::filesystem::absolute(file).string(); };
  json["images"] = {{"left", absolute(measured.left_file)}, {"right", absolute(measured.right_file)}};
  json["calibration"] = absolute(measured.calib_file);
  return json;
}

// The picture of one detection, and of its fit when there is one.
void WriteMeasuredOverlay(const std::string& dir, const std::string& name, const Measured& measured,
                          const StereoCalibration& calibration, const FitResult* fit, const std::string& title) {
  OverlayInput input;
  input.left = &measured.left;
  input.right = &measured.right;
  input.calibration = &calibration;
  input.detection = &measured.markers;
  if (fit != nullptr && fit->status != FitStatus::kFailed) input.fit = SkeletonOfFit(*fit);
  input.title = title;
  WriteOverlay(dir, name, input);
}

std::string DetectionTitle(const Measured& measured) {
  return StrCat(measured.markers.markers_in_cam1.NumPresent(), "/", kNumMarkers, " markers triangulated");
}

// A line of a --pairs list: two image paths, relative ones taken from the list's folder.
std::pair<std::string, std::string> PairOfLine(const std::string& line, const std::filesystem::path& folder,
                                               const std::string& context) {
  std::istringstream words(line);
  std::vector<std::string> paths;
  for (std::string w; words >> w;) paths.push_back(w);
  HANDFIT_CHECK(paths.size() == 2, context << ": expected two image paths (left right), got " << paths.size());
  for (std::string& p : paths) {
    if (std::filesystem::path(p).is_relative()) p = (folder / p).string();
  }
  return {paths[0], paths[1]};
}

// --pairs: one detection per pair, one JSON line each in the list's order ("line": n); a pair that
// cannot be read or measured writes {"status": "error", "message": ..., "line": n} and the others
// still run. Lines that are blank or start with '#' are skipped.
void RunDetectPairs(const DetectArgs& args) {
  CheckInputFile(args.pairs_file, "detect: the pair list");
  const Measurer measure(args);
  std::ifstream in(args.pairs_file);
  HANDFIT_CHECK(in.good(), "detect: cannot read the pair list '" << args.pairs_file << "'");
  const std::filesystem::path folder = std::filesystem::path(args.pairs_file).parent_path();
  LineOutput out(args.out_file);
  long line_no = 0, pairs = 0, errors = 0, markers = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    Json record;
    try {
      const auto [left, right] = PairOfLine(line, folder, args.pairs_file + " line " + std::to_string(line_no));
      const Measured result = measure(left, right);
      record = MeasuredToJson(result);
      markers += result.markers.markers_in_cam1.NumPresent();
      if (!args.overlay_dir.empty()) {
        WriteMeasuredOverlay(args.overlay_dir, FramePictureName(line_no), result, measure.calibration, nullptr,
                             StrCat("line ", line_no, ": ", DetectionTitle(result)));
      }
      ++pairs;
    } catch (const std::exception& e) {
      record = {{"status", "error"}, {"message", e.what()}};
      ++errors;
    }
    record["line"] = line_no;
    out.Write(record.dump() + "\n");
  }
  out.Close();
  MessageStream(args.out_file) << "detected " << pairs << " pairs (" << markers << " markers triangulated), " << errors
                               << " pairs failed\nwrote " << args.out_file << "\n";
}

void PrintSummary(const Measured& measured, std::ostream& out) {
  const StereoMarkers& result = measured.markers;
  const auto& names = MarkerNames();
  out << "markers: " << result.markers_in_cam1.NumPresent() << "/" << kNumMarkers << " measured (camera-1 frame)\n";
  for (int m = 0; m < kNumMarkers; ++m) {
    const MarkerDiagnostics& d = result.diagnostics[m];
    out << "  " << names[m] << ": " << MarkerStatusName(d.status);
    if (d.status == MarkerStatus::kOk) {
      const Eigen::Vector3d& p = *result.markers_in_cam1.position_mm[m];
      out << " (" << p.x() << ", " << p.y() << ", " << p.z() << ") mm, epipolar " << d.epipolar_distance_px
          << " px, reprojection " << d.reprojection_error_px << " px";
    }
    out << "\n";
  }
  for (const std::string& hint : measured.hints) out << "hint: " << hint << "\n";
}

void RunDetect(const DetectArgs& args) {
  const bool one_pair = !args.left_file.empty() || !args.right_file.empty();
  HANDFIT_CHECK(one_pair != !args.pairs_file.empty(),
                "detect: give either --left and --right, or --pairs LIST, not both");
  if (!args.pairs_file.empty()) {
    RunDetectPairs(args);
    return;
  }
  HANDFIT_CHECK(!args.left_file.empty() && !args.right_file.empty(), "detect: give both --left and --right");
  const Measurer measure(args);
  const Measured result = measure(args.left_file, args.right_file);
  WriteJsonFile(args.out_file, MeasuredToJson(result));
  PrintSummary(result, MessageStream(args.out_file));
  if (!args.overlay_dir.empty()) {
    WriteMeasuredOverlay(args.overlay_dir, "detect.png", result, measure.calibration, nullptr, DetectionTitle(result));
    MessageStream(args.out_file) << "wrote " << (std::filesystem::path(args.overlay_dir) / "detect.png").string()
                                 << "\n";
  }
  MessageStream(args.out_file) << "wrote " << args.out_file << "\n";
}

void RunTrack(const DetectArgs& args) {
  const FitOptions options =
      FitOptionsFromCli("track", args.method, DefaultedHandScale(args.hand_scale, args.hand), args.prior);
  const Measurer measure(args);
  const Measured measured = measure(args.left_file, args.right_file);
  PrintSummary(measured, MessageStream(args.out_file));
  const HandFitter fitter(HandModelFromCli("track", args.hand));
  const FitResult fit = FitObservations(fitter, measured.markers.Observations(), options, !args.ignore_rays);
  Json json = FitResultToJson(fit);
  json["frame"] = "camera1";
  json["detection"] = MeasuredToJson(measured);
  WriteJsonFile(args.out_file, json);
  if (!args.overlay_dir.empty()) {
    WriteMeasuredOverlay(args.overlay_dir, "track.png", measured, measure.calibration, &fit, FitTitle(fit));
    MessageStream(args.out_file) << "wrote " << (std::filesystem::path(args.overlay_dir) / "track.png").string()
                                 << "\n";
  }
  MessageStream(args.out_file) << fit.Summary() << "\nwrote " << args.out_file << "\n";
  HANDFIT_CHECK(fit.status != FitStatus::kFailed, "track: fit failed: " << fit.message);
}

}  // namespace

void RegisterDetectCommands(CLI::App& app) {
  auto detect_args = std::make_shared<DetectArgs>();
  CLI::App* detect = app.add_subcommand(
      "detect", "Detect the seven coloured markers in a stereo pair and triangulate them (camera-1 frame, mm)");
  AddDetectOptions(detect, detect_args.get(), /*one_pair_required=*/false);
  detect->add_option("--pairs", detect_args->pairs_file,
                     "instead of --left/--right: a text file of stereo pairs, one 'LEFT RIGHT' per line (relative "
                     "paths from its folder); --out is then JSON Lines, one detection per pair, for fit --track");
  detect->add_option("--out", detect_args->out_file,
                     "markers JSON (the fitter's input format plus diagnostics), or JSON Lines with --pairs")
      ->required();
  detect->callback([detect_args] { RunDetect(*detect_args); });

  auto track_args = std::make_shared<DetectArgs>();
  CLI::App* track =
      app.add_subcommand("track", "Detect, triangulate and fit the hand model to a stereo pair in one call");
  AddDetectOptions(track, track_args.get(), /*one_pair_required=*/true);
  track->add_option("--method", track_args->method, "paper | exact | refined | generic")->capture_default_str();
  track->add_option("--hand-scale", track_args->hand_scale,
                    std::string(kHandScaleHelp) + "; default 'auto', with --hand-model 'model' (the hand file's size)");
  AddHandOptions(track, &track_args->hand);
  AddFingerPriorOptions(track, &track_args->prior);
  AddIgnoreRaysFlag(track, &track_args->ignore_rays);
  track->add_option("--out", track_args->out_file, "fit JSON (as handfit fit writes, plus the detection)")->required();
  track->callback([track_args] { RunTrack(*track_args); });
}

}  // namespace handfit::cli
