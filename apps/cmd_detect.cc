// handfit detect: find the seven coloured markers in a stereo pair and triangulate them.
// handfit track: detect, triangulate and fit the hand model in one call.

#include <cmath>
#include <iostream>
#include <memory>
#include <string>

#include "apps/commands.h"
#include "apps/fit_options_cli.h"
#include "core/check.h"
#include "core/json_io.h"
#include "core/palette.h"
#include "fitter/fitter.h"
#include "hand/hand_model.h"
#include "vision/calibration_io.h"
#include "vision/image_io.h"
#include "vision/stereo_markers.h"

namespace handfit::cli {
namespace {

struct DetectArgs {
  std::string left_file;
  std::string right_file;
  std::string calib_file;
  std::string palette_file;
  std::string out_file;
  double marker_radius_mm = StereoMatchOptions().marker_radius_mm;
  double max_epipolar_px = StereoMatchOptions().max_epipolar_distance_px;
  // track only
  std::string method = "exact";
  std::string hand_scale;
  FingerPriorArgs prior;
  bool ignore_rays = false;
};

void AddDetectOptions(CLI::App* cmd, DetectArgs* args) {
  cmd->add_option("--left", args->left_file, "left (camera 1) image: PNG, JPEG, ...")->required();
  cmd->add_option("--right", args->right_file, "right (camera 2) image")->required();
  cmd->add_option("--calib", args->calib_file,
                  "stereo calibration, OpenCV FileStorage YAML/JSON with cv::stereoCalibrate names (T in mm)")
      ->required();
  cmd->add_option("--palette", args->palette_file, "marker palette JSON (default: assets/markers.json)");
  cmd->add_option("--marker-radius-mm", args->marker_radius_mm,
                  "physical marker radius used to check blob sizes (0 disables the check)")
      ->capture_default_str();
  cmd->add_option("--max-epipolar-px", args->max_epipolar_px, "largest accepted epipolar distance, pixels")
      ->capture_default_str();
}

StereoMarkers Measure(const DetectArgs& args) {
  const StereoCalibration calibration = ReadStereoCalibration(args.calib_file);
  const Palette palette = args.palette_file.empty() ? DefaultPalette() : LoadPalette(args.palette_file);
  const ImageRgb8 left = ReadImageRgb(args.left_file);
  const ImageRgb8 right = ReadImageRgb(args.right_file);
  CheckImageSizesMatch(calibration, {left.width, left.height}, {right.width, right.height},
                       StrCat("'", args.left_file, "' and '", args.right_file, "' with '", args.calib_file, "'"));
  StereoMatchOptions options;
  options.marker_radius_mm = args.marker_radius_mm;
  options.max_epipolar_distance_px = args.max_epipolar_px;
  const MarkerDetector detector(palette);
  return DetectStereoMarkers(left, right, calibration, detector, options);
}

void PrintSummary(const StereoMarkers& result) {
  const auto& names = MarkerNames();
  std::cout << "markers: " << result.markers_in_cam1.NumPresent() << "/" << kNumMarkers << " measured (camera-1 frame)\n";
  for (int m = 0; m < kNumMarkers; ++m) {
    const MarkerDiagnostics& d = result.diagnostics[m];
    std::cout << "  " << names[m] << ": " << MarkerStatusName(d.status);
    if (d.status == MarkerStatus::kOk) {
      const Eigen::Vector3d& p = *result.markers_in_cam1.position_mm[m];
      std::cout << " (" << p.x() << ", " << p.y() << ", " << p.z() << ") mm, epipolar " << d.epipolar_distance_px
                << " px, reprojection " << d.reprojection_error_px << " px";
    }
    std::cout << "\n";
  }
}

void RunDetect(const DetectArgs& args) {
  const StereoMarkers result = Measure(args);
  WriteJsonFile(args.out_file, StereoMarkersToJson(result));
  PrintSummary(result);
  std::cout << "wrote " << args.out_file << "\n";
}

void RunTrack(const DetectArgs& args) {
  const FitOptions options = FitOptionsFromCli("track", args.method, args.hand_scale, args.prior);
  const StereoMarkers markers = Measure(args);
  PrintSummary(markers);
  const HandFitter fitter{HandModel()};
  const FitResult fit = FitObservations(fitter, markers.Observations(), options, !args.ignore_rays);
  Json json = FitResultToJson(fit);
  json["frame"] = "camera1";
  json["detection"] = StereoMarkersToJson(markers);
  WriteJsonFile(args.out_file, json);
  std::cout << fit.Summary() << "\nwrote " << args.out_file << "\n";
  HANDFIT_CHECK(fit.status != FitStatus::kFailed, "track: fit failed: " << fit.message);
}

}  // namespace

void RegisterDetectCommands(CLI::App& app) {
  auto detect_args = std::make_shared<DetectArgs>();
  CLI::App* detect = app.add_subcommand(
      "detect", "Detect the seven coloured markers in a stereo pair and triangulate them (camera-1 frame, mm)");
  AddDetectOptions(detect, detect_args.get());
  detect->add_option("--out", detect_args->out_file, "markers JSON (the fitter's input format plus diagnostics)")
      ->required();
  detect->callback([detect_args] { RunDetect(*detect_args); });

  auto track_args = std::make_shared<DetectArgs>();
  CLI::App* track =
      app.add_subcommand("track", "Detect, triangulate and fit the hand model to a stereo pair in one call");
  AddDetectOptions(track, track_args.get());
  track->add_option("--method", track_args->method, "paper | exact | refined | generic")->capture_default_str();
  track->add_option("--hand-scale", track_args->hand_scale, "uniform hand scale in [0.5, 2], or 'auto'");
  AddFingerPriorOptions(track, &track_args->prior);
  AddIgnoreRaysFlag(track, &track_args->ignore_rays);
  track->add_option("--out", track_args->out_file, "fit JSON (as handfit fit writes, plus the detection)")->required();
  track->callback([track_args] { RunTrack(*track_args); });
}

}  // namespace handfit::cli
