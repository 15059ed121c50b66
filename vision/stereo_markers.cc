#include "vision/stereo_markers.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "vision/calibration_io.h"

namespace handfit {
namespace {

constexpr size_t kMaxRejectedMessages = 16;

void AddRejected(MarkerDiagnostics& d, std::string message) {
  if (d.rejected.size() < kMaxRejectedMessages) d.rejected.push_back(std::move(message));
}

std::string Px(const Eigen::Vector2d& p) { return StrCat("(", std::round(p.x() * 10) / 10, ", ", std::round(p.y() * 10) / 10, ")"); }

Json Vector2ToJson(const Eigen::Vector2d& v) { return Json::array({v.x(), v.y()}); }

struct PairChoice {
  double score = 0;
  Eigen::Vector2d left_px = Eigen::Vector2d::Zero(), right_px = Eigen::Vector2d::Zero();
  double epipolar_distance_px = 0, reprojection_error_px = 0, depth_mm = 0, confidence = 0;
  double left_radius_px = 0, right_radius_px = 0;
  int left_area_px = 0, right_area_px = 0;
  Eigen::Vector3d p_in_cam1 = Eigen::Vector3d::Zero();
};

// Centre of a partly hidden sphere of known angular radius from points of its visible
// silhouette, exact under perspective and lens distortion: the silhouette rays make the angle
// alpha = asin(R / distance) with the ray to the centre, so this is a circle fit on the sphere
// of ray directions (Gauss-Newton on the tangent plane; points more than ~1 px off dropped
// after the first rounds). A circle fit in pixels is biased wherever perspective makes the
// sphere's image an ellipse (towards the image border). Returns the pixel of the centre ray.
Eigen::Vector2d FitSphereCentrePx(const CameraIntrinsics& camera, const std::vector<Eigen::Vector2d>& outline_px,
                                  const Eigen::Vector2d& start_px, double alpha_rad) {
  std::vector<Eigen::Vector3d> rays;
  rays.reserve(outline_px.size());
  for (const Eigen::Vector2d& p : outline_px) rays.push_back(PixelToNormalized(camera, p).homogeneous().normalized());
  Eigen::Vector3d d = PixelToNormalized(camera, start_px).homogeneous().normalized();
  const double outlier_rad = 1.0 / (0.5 * (camera.fx_px + camera.fy_px));
  for (int iter = 0; iter < 15; ++iter) {
    const Eigen::Vector3d e1 = d.unitOrthogonal();
    const Eigen::Vector3d e2 = d.cross(e1);
    Eigen::Matrix2d jtj = Eigen::Matrix2d::Zero();
    Eigen::Vector2d jtr = Eigen::Vector2d::Zero();
    int used = 0;
    for (const Eigen::Vector3d& r : rays) {
      const double angle = std::acos(std::clamp(r.dot(d), -1.0, 1.0));
      const double sin_angle = std::sin(angle);
      if (sin_angle < 1e-9) continue;
      const double residual = angle - alpha_rad;
      if (iter >= 3 && std::fabs(residual) > outlier_rad) continue;
      const Eigen::Vector2d j(-r.dot(e1) / sin_angle, -r.dot(e2) / sin_angle);
      jtj += j * j.transpose();
      jtr += j * residual;
      ++used;
    }
    if (used < 3) break;
    const Eigen::Vector2d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) break;
    d = (d + step.x() * e1 + step.y() * e2).normalized();
    if (step.norm() < 1e-9) break;
  }
  const auto px = ProjectToPixel(camera, d);
  return px && px->allFinite() ? *px : start_px;
}

}  // namespace

void StereoMatchOptions::Check() const {
  HANDFIT_CHECK(max_epipolar_distance_px > 0, "stereo: max_epipolar_distance_px must be > 0, got "
                                                  << max_epipolar_distance_px);
  HANDFIT_CHECK(max_reprojection_error_px > 0, "stereo: max_reprojection_error_px must be > 0, got "
                                                   << max_reprojection_error_px);
  HANDFIT_CHECK(max_log_radius_ratio > 0, "stereo: max_log_radius_ratio must be > 0, got " << max_log_radius_ratio);
  HANDFIT_CHECK(marker_radius_mm >= 0 && std::isfinite(marker_radius_mm),
                "stereo: marker_radius_mm must be >= 0 (0 disables the size check), got " << marker_radius_mm);
  HANDFIT_CHECK(max_log_size_error > 0, "stereo: max_log_size_error must be > 0, got " << max_log_size_error);
  HANDFIT_CHECK(min_depth_mm >= 0 && max_depth_mm > min_depth_mm,
                "stereo: need 0 <= min_depth_mm < max_depth_mm, got " << min_depth_mm << ", " << max_depth_mm);
  HANDFIT_CHECK(max_hand_extent_mm >= 0, "stereo: max_hand_extent_mm must be >= 0, got " << max_hand_extent_mm);
  triangulation.Check();
}

std::string MarkerStatusName(MarkerStatus status) {
  switch (status) {
    case MarkerStatus::kOk: return "ok";
    case MarkerStatus::kMissingLeft: return "missing_left";
    case MarkerStatus::kMissingRight: return "missing_right";
    case MarkerStatus::kMissingBoth: return "missing_both";
    case MarkerStatus::kInconsistent: return "inconsistent";
  }
  return "unknown";
}

namespace {

// The camera-1 ray of each marker found in one view only, through its best candidate's centre.
std::array<std::optional<MarkerRay>, kNumMarkers> OneViewRays(const StereoMarkers& markers,
                                                              const StereoCalibration& calibration) {
  const Eigen::Isometry3d cam1_from_cam2 = calibration.Cam2FromCam1().inverse();
  const auto direction = [](const CameraIntrinsics& camera, const Eigen::Vector2d& px) -> Eigen::Vector3d {
    return PixelToNormalized(camera, px).homogeneous().normalized();
  };
  std::array<std::optional<MarkerRay>, kNumMarkers> rays;
  for (int m = 0; m < kNumMarkers; ++m) {
    const MarkerStatus status = markers.diagnostics[m].status;
    if (status == MarkerStatus::kMissingRight && markers.left.markers[m].Found()) {
      rays[m] = MarkerRay{Eigen::Vector3d::Zero(),
                          direction(calibration.camera1, markers.left.markers[m].candidates.front().centroid_px)};
    } else if (status == MarkerStatus::kMissingLeft && markers.right.markers[m].Found()) {
      rays[m] = MarkerRay{cam1_from_cam2.translation(),
                          cam1_from_cam2.linear() *
                              direction(calibration.camera2, markers.right.markers[m].candidates.front().centroid_px)};
    }
  }
  return rays;
}

}  // namespace

MarkerObservations StereoMarkers::Observations() const { return {markers_in_cam1, rays_in_cam1}; }

StereoMarkers MatchAndTriangulate(const ViewDetections& left,
                                  const ViewDetections& right,
                                  const StereoCalibration& calibration,
                                  const StereoMatchOptions& options) {
  options.Check();
  StereoMarkers out;
  out.left = left;
  out.right = right;
  const std::vector<CalibratedView> views = StereoViews(calibration);
  const Eigen::Isometry3d cam2_from_cam1 = calibration.Cam2FromCam1();
  const auto& names = MarkerNames();
  std::array<std::vector<PairChoice>, kNumMarkers> choices;
  for (int m = 0; m < kNumMarkers; ++m) {
    MarkerDiagnostics& d = out.diagnostics[m];
    const auto& lc = left.markers[m].candidates;
    const auto& rc = right.markers[m].candidates;
    d.left_candidates = static_cast<int>(lc.size());
    d.right_candidates = static_cast<int>(rc.size());
    for (const auto& r : left.markers[m].rejected) AddRejected(d, StrCat("left blob at ", Px(r.blob.centroid_px), ": ", r.reason));
    for (const auto& r : right.markers[m].rejected) AddRejected(d, StrCat("right blob at ", Px(r.blob.centroid_px), ": ", r.reason));
    if (lc.empty() || rc.empty()) {
      d.status = lc.empty() && rc.empty() ? MarkerStatus::kMissingBoth
                 : lc.empty()             ? MarkerStatus::kMissingLeft
                                          : MarkerStatus::kMissingRight;
      d.message = StrCat(names[m], ": no candidate blob in the ",
                         lc.empty() && rc.empty() ? "left and right views" : lc.empty() ? "left view" : "right view");
      continue;
    }
    for (size_t i = 0; i < lc.size(); ++i) {
      for (size_t j = 0; j < rc.size(); ++j) {
        ++d.pairs_tested;
        const BlobCandidate& a = lc[i];
        const BlobCandidate& b = rc[j];
        const std::string pair = StrCat("pair left ", Px(a.centroid_px), " / right ", Px(b.centroid_px), ": ");
        const double epi0 = EpipolarDistancePx(calibration, a.centroid_px, b.centroid_px);
        if (!(epi0 <= options.max_epipolar_distance_px)) {
          AddRejected(d, StrCat(pair, "epipolar distance ", epi0, " px > ", options.max_epipolar_distance_px, " px"));
          continue;
        }
        auto point = TriangulatePoint(views, {a.centroid_px, b.centroid_px}, options.triangulation);
        if (!point) {
          AddRejected(d, StrCat(pair, "no triangulation (parallel rays or behind a camera)"));
          continue;
        }
        // Refit each sphere centre on its silhouette rays with the angular radius the
        // triangulated distance predicts for a marker of known size (exact under perspective,
        // where the area centroid of the sphere's elliptical image is not the centre's
        // projection, and for partly hidden spheres), then triangulate again (twice).
        Eigen::Vector2d a_px = a.centroid_px, b_px = b.centroid_px;
        if (options.marker_radius_mm > 0 && (!a.outline_px.empty() || !b.outline_px.empty())) {
          for (int round = 0; round < 2 && point; ++round) {
            const auto alpha_rad = [&](const Eigen::Vector3d& p_in_cam) {
              return std::asin(std::min(1.0, options.marker_radius_mm / std::max(p_in_cam.norm(), 1e-9)));
            };
            if (!a.outline_px.empty()) {
              a_px = FitSphereCentrePx(calibration.camera1, a.outline_px, a_px, alpha_rad(point->p_in_ref));
            }
            if (!b.outline_px.empty()) {
              b_px = FitSphereCentrePx(calibration.camera2, b.outline_px, b_px, alpha_rad(cam2_from_cam1 * point->p_in_ref));
            }
            auto refined = TriangulatePoint(views, {a_px, b_px}, options.triangulation);
            if (!refined) break;
            point = refined;
          }
        }
        const double epi = EpipolarDistancePx(calibration, a_px, b_px);
        const double z1 = point->p_in_ref.z();
        const double z2 = (cam2_from_cam1 * point->p_in_ref).z();
        if (!(z1 >= options.min_depth_mm && z1 <= options.max_depth_mm)) {
          AddRejected(d, StrCat(pair, "depth ", z1, " mm outside [", options.min_depth_mm, ", ", options.max_depth_mm,
                                "] mm"));
          continue;
        }
        if (!(point->max_reprojection_error_px <= options.max_reprojection_error_px)) {
          AddRejected(d, StrCat(pair, "reprojection error ", point->max_reprojection_error_px, " px > ",
                                options.max_reprojection_error_px, " px"));
          continue;
        }
        // Radii agree after the perspective scale f / z of each camera.
        const double f1 = 0.5 * (calibration.camera1.fx_px + calibration.camera1.fy_px);
        const double f2 = 0.5 * (calibration.camera2.fx_px + calibration.camera2.fy_px);
        const double log_ratio = std::log(a.radius_px / b.radius_px) - std::log((f1 / z1) / (f2 / z2));
        if (!(std::fabs(log_ratio) <= options.max_log_radius_ratio)) {
          AddRejected(d, StrCat(pair, "blob radii ", a.radius_px, " / ", b.radius_px, " px disagree (|log ratio| ",
                                std::fabs(log_ratio), " > ", options.max_log_radius_ratio, ")"));
          continue;
        }
        double size_error = 0.0;
        if (options.marker_radius_mm > 0) {
          const double expected1 = f1 * options.marker_radius_mm / z1;
          const double expected2 = f2 * options.marker_radius_mm / z2;
          size_error = 0.5 * (std::log(a.radius_px / expected1) + std::log(b.radius_px / expected2));
          if (!(std::fabs(size_error) <= options.max_log_size_error)) {
            AddRejected(d, StrCat(pair, "blob radius ", a.radius_px, " px does not fit a ", options.marker_radius_mm,
                                  " mm marker at ", z1, " mm (expected ", expected1, " px)"));
            continue;
          }
        }
        const double confidence = a.confidence * b.confidence;
        const double score = epi * epi + point->max_reprojection_error_px * point->max_reprojection_error_px +
                             4.0 * log_ratio * log_ratio + size_error * size_error -
                             0.5 * std::log(std::max(confidence, 1e-6));
        PairChoice choice;
        choice.score = score;
        choice.left_px = a_px;
        choice.right_px = b_px;
        choice.epipolar_distance_px = epi;
        choice.reprojection_error_px = point->max_reprojection_error_px;
        choice.depth_mm = z1;
        choice.confidence = confidence;
        choice.left_radius_px = a.radius_px;
        choice.right_radius_px = b.radius_px;
        choice.left_area_px = a.area_px;
        choice.right_area_px = b.area_px;
        choice.p_in_cam1 = point->p_in_ref;
        choices[m].push_back(choice);
      }
    }
    std::stable_sort(choices[m].begin(), choices[m].end(),
                     [](const PairChoice& x, const PairChoice& y) { return x.score < y.score; });
    if (!choices[m].empty()) d.status = MarkerStatus::kOk;
    if (d.status == MarkerStatus::kOk) {
      d.message = StrCat(names[m], ": ok");
    } else {
      d.status = MarkerStatus::kInconsistent;
      d.message = StrCat(names[m], ": ", d.pairs_tested,
                         " left/right candidate pairs tested, none consistent (see rejected)");
    }
  }
  // One hand: every marker lies within max_hand_extent_mm of the median of the best picks. A
  // spurious blob that happens to be epipolar-consistent with a true one triangulates far from
  // the hand; the next consistent pair is taken instead, or the marker is reported inconsistent.
  std::vector<double> xs, ys, zs;
  for (int m = 0; m < kNumMarkers; ++m) {
    if (choices[m].empty()) continue;
    xs.push_back(choices[m].front().p_in_cam1.x());
    ys.push_back(choices[m].front().p_in_cam1.y());
    zs.push_back(choices[m].front().p_in_cam1.z());
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const bool use_extent = options.max_hand_extent_mm > 0 && xs.size() >= 3;
  const Eigen::Vector3d centre = use_extent ? Eigen::Vector3d(median(xs), median(ys), median(zs)) : Eigen::Vector3d::Zero();
  for (int m = 0; m < kNumMarkers; ++m) {
    MarkerDiagnostics& d = out.diagnostics[m];
    if (choices[m].empty()) continue;
    const PairChoice* pick = nullptr;
    for (const PairChoice& c : choices[m]) {
      const double dist = (c.p_in_cam1 - centre).norm();
      if (!use_extent || dist <= options.max_hand_extent_mm) {
        pick = &c;
        break;
      }
      AddRejected(d, StrCat("pair left ", Px(c.left_px), " / right ", Px(c.right_px), ": ", dist,
                            " mm from the other markers' median (> ", options.max_hand_extent_mm, " mm)"));
    }
    if (pick == nullptr) {
      d.status = MarkerStatus::kInconsistent;
      d.message = StrCat(names[m], ": every consistent pair lies farther than ", options.max_hand_extent_mm,
                         " mm from the other markers");
      continue;
    }
    d.left_px = pick->left_px;
    d.right_px = pick->right_px;
    d.epipolar_distance_px = pick->epipolar_distance_px;
    d.reprojection_error_px = pick->reprojection_error_px;
    d.depth_mm = pick->depth_mm;
    d.confidence = pick->confidence;
    d.left_radius_px = pick->left_radius_px;
    d.right_radius_px = pick->right_radius_px;
    d.left_area_px = pick->left_area_px;
    d.right_area_px = pick->right_area_px;
    out.markers_in_cam1.position_mm[m] = pick->p_in_cam1;
    if (choices[m].size() > 1) AddRejected(d, StrCat(choices[m].size() - 1, " other consistent pair(s) scored worse"));
  }
  out.rays_in_cam1 = OneViewRays(out, calibration);
  return out;
}

StereoMarkers DetectStereoMarkers(const ImageRgb8& left,
                                  const ImageRgb8& right,
                                  const StereoCalibration& calibration,
                                  const MarkerDetector& detector,
                                  const StereoMatchOptions& options) {
  calibration.Check();
  CheckImageSizesMatch(calibration, {left.width, left.height}, {right.width, right.height});
  return MatchAndTriangulate(detector.Detect(left), detector.Detect(right), calibration, options);
}

Json StereoMarkersToJson(const StereoMarkers& result) {
  Json json = MarkerObservationsToJson(result.Observations());
  json["frame"] = "camera1";
  Json diagnostics = Json::object();
  const auto& names = MarkerNames();
  for (int m = 0; m < kNumMarkers; ++m) {
    const MarkerDiagnostics& d = result.diagnostics[m];
    Json j;
    j["status"] = MarkerStatusName(d.status);
    j["message"] = d.message;
    j["left_px"] = d.left_px ? Vector2ToJson(*d.left_px) : Json(nullptr);
    j["right_px"] = d.right_px ? Vector2ToJson(*d.right_px) : Json(nullptr);
    if (d.status == MarkerStatus::kOk) {
      j["epipolar_distance_px"] = d.epipolar_distance_px;
      j["reprojection_error_px"] = d.reprojection_error_px;
      j["depth_mm"] = d.depth_mm;
      j["confidence"] = d.confidence;
      j["left_radius_px"] = d.left_radius_px;
      j["right_radius_px"] = d.right_radius_px;
      j["left_area_px"] = d.left_area_px;
      j["right_area_px"] = d.right_area_px;
    }
    j["left_candidates"] = d.left_candidates;
    j["right_candidates"] = d.right_candidates;
    j["pairs_tested"] = d.pairs_tested;
    j["rejected"] = d.rejected;
    diagnostics[names[m]] = j;
  }
  json["diagnostics"] = diagnostics;
  return json;
}

}  // namespace handfit
