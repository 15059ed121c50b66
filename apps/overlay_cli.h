#pragma once
// `--overlay DIR` of detect, track and fit --track: one picture per detection or fit, both views
// side by side (vision/fit_overlay.h), with the hand's skeleton topology from hand/joints.h.

#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include "core/check.h"
#include "core/json_io.h"
#include "fitter/fitter.h"
#include "hand/joints.h"
#include "vision/calibration_io.h"
#include "vision/fit_overlay.h"
#include "vision/image_io.h"
#include "vision/stereo_markers.h"

namespace handfit::cli {

inline constexpr const char* kOverlayHelp =
    "write a picture of each detection and fit into this folder: both views, the blobs with their labels, the "
    "epipolar pairing, the fitted skeleton and markers reprojected, guessed fingers dashed grey";

// The 21 keypoints joined as the hand's bones (wrist -> each finger's chain, the MP knuckles of
// fingers II-V across the palm); a finger that no marker informs is marked guessed. Points in the
// fit's frame, which the callers give in camera 1's.
inline OverlaySkeleton SkeletonOf(const std::array<Eigen::Vector3d, kNumKeypoints>& keypoints,
                                  const std::array<bool, kNumFingers>& guessed) {
  OverlaySkeleton s;
  s.points_in_cam1.assign(keypoints.begin(), keypoints.end());
  for (int f = 0; f < kNumFingers; ++f) {
    const int first = 1 + 4 * f;
    s.bones.push_back({0, first, f, guessed[static_cast<size_t>(f)]});
    for (int k = first; k < first + 3; ++k) s.bones.push_back({k, k + 1, f, guessed[static_cast<size_t>(f)]});
  }
  for (int f = 1; f + 1 < kNumFingers; ++f) s.bones.push_back({1 + 4 * f, 1 + 4 * (f + 1), 5, false});
  return s;
}

inline OverlaySkeleton SkeletonOfFit(const FitResult& fit) {
  OverlaySkeleton s = SkeletonOf(fit.keypoints, fit.finger_guessed);
  for (int m = 0; m < kNumMarkers; ++m) s.markers_in_cam1[static_cast<size_t>(m)] = fit.fitted_markers[m];
  return s;
}

// "ok refined E=0.0021: <message>": the fit's status line for the picture's title.
inline std::string FitTitle(const FitResult& fit) {
  return StrCat(FitStatusName(fit.status), " ", FitMethodName(fit.method), " E=", fit.error_rate,
                fit.message.empty() ? "" : ": ", fit.message);
}

// Draws and writes DIR/name (PNG); creates DIR.
inline void WriteOverlay(const std::string& dir, const std::string& name, const OverlayInput& input) {
  std::filesystem::create_directories(dir);
  WriteImageRgb((std::filesystem::path(dir) / name).string(), DrawStereoOverlay(input));
}

// "frame_000012.png" for input line 12.
inline std::string FramePictureName(long line) {
  std::string digits = std::to_string(line);
  return "frame_" + std::string(digits.size() < 6 ? 6 - digits.size() : 0, '0') + digits + ".png";
}

// [x, y] in pixels, or nullopt for anything else.
inline std::optional<Eigen::Vector2d> PixelFromJson(const Json& j) {
  if (!j.is_array() || j.size() != 2 || !j[0].is_number() || !j[1].is_number()) return std::nullopt;
  return Eigen::Vector2d(j[0].get<double>(), j[1].get<double>());
}

// The chosen blobs of a `handfit detect` line ("diagnostics": left_px, right_px and radii), as
// far as the picture needs them; markers without them are left undetected.
inline StereoMarkers DetectionFromJson(const Json& line) {
  StereoMarkers d;
  if (!line.contains("diagnostics") || !line["diagnostics"].is_object()) return d;
  for (int m = 0; m < kNumMarkers; ++m) {
    const std::string& name = MarkerNames()[m];
    if (!line["diagnostics"].contains(name)) continue;
    const Json& j = line["diagnostics"][name];
    MarkerDiagnostics& diag = d.diagnostics[static_cast<size_t>(m)];
    if (j.contains("left_px")) diag.left_px = PixelFromJson(j["left_px"]);
    if (j.contains("right_px")) diag.right_px = PixelFromJson(j["right_px"]);
    diag.left_radius_px = j.value("left_radius_px", 4.0);
    diag.right_radius_px = j.value("right_radius_px", 4.0);
  }
  return d;
}

// fit --track --overlay: each line's pictures from the images and calibration `handfit detect`
// recorded in it ("images", "calibration"); the calibrations are read once per file.
class LineOverlays {
 public:
  // `name`: the one picture's file name (a single fit), or "" for one per line (FramePictureName).
  explicit LineOverlays(std::string dir, std::string name = "") : dir_(std::move(dir)), name_(std::move(name)) {}
  void Write(long line_no, const Json& line, const FitResult& fit) {
    HANDFIT_CHECK(line.contains("images") && line.contains("calibration"),
                  "--overlay needs each line's images and calibration: lines as handfit detect --pairs writes them");
    const std::string calib_file = line["calibration"].get<std::string>();
    auto it = calibrations_.find(calib_file);
    if (it == calibrations_.end()) it = calibrations_.emplace(calib_file, ReadStereoCalibration(calib_file)).first;
    const ImageRgb8 left = ReadImageRgb(line["images"]["left"].get<std::string>());
    const ImageRgb8 right = ReadImageRgb(line["images"]["right"].get<std::string>());
    const StereoMarkers detection = DetectionFromJson(line);
    OverlayInput input;
    input.left = &left;
    input.right = &right;
    input.calibration = &it->second;
    input.detection = &detection;
    if (fit.status != FitStatus::kFailed) input.fit = SkeletonOfFit(fit);
    input.title = name_.empty() ? StrCat("line ", line_no, ": ", FitTitle(fit)) : FitTitle(fit);
    WriteOverlay(dir_, name_.empty() ? FramePictureName(line_no) : name_, input);
  }

 private:
  std::string dir_, name_;
  std::map<std::string, StereoCalibration> calibrations_;
};

}  // namespace handfit::cli
