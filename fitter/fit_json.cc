// FitResultToJson: the output object of `handfit fit` (docs/fitter.md, "Output").

#include <cmath>

#include "core/units.h"
#include "fitter/fitter.h"
#include "hand/pose_io.h"

namespace handfit {
namespace {

// Never a NaN in the output: non-finite numbers become null (and cannot occur by design).
Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json Vec(const Eigen::Vector3d& v) { return Json::array({Number(v.x()), Number(v.y()), Number(v.z())}); }

}  // namespace

Json FitResultToJson(const FitResult& result) {
  Json out = Json::object();
  out["status"] = FitStatusName(result.status);
  out["message"] = result.message;
  out["method"] = FitMethodName(result.method);
  out["hand"] = SideName(result.hand);
  out["hand_scale"] = Number(result.hand_scale);
  const bool have_pose = result.status != FitStatus::kFailed;
  if (have_pose) {
    Json angles = Json::object();
    for (int dof = kWristRx; dof < kNumDofs; ++dof) angles[DofNames()[dof]] = Number(RadToDeg(result.pose[dof]));
    out["angles_deg"] = angles;
    const Eigen::Isometry3d world_from_wrist = result.pose.WorldFromWrist();
    Json rot = Json::array();
    for (int r = 0; r < 3; ++r) {
      rot.push_back(Json::array({Number(world_from_wrist.linear()(r, 0)), Number(world_from_wrist.linear()(r, 1)),
                                 Number(world_from_wrist.linear()(r, 2))}));
    }
    out["wrist"] = {{"translation_mm", Vec(world_from_wrist.translation())},
                    {"rotation_deg",
                     {Number(RadToDeg(result.pose[kWristRx])), Number(RadToDeg(result.pose[kWristRy])),
                      Number(RadToDeg(result.pose[kWristRz]))}},
                    {"world_from_wrist_rotation", rot}};
    out["pose"] = PoseToJson(result.pose);
    Json markers = Json::object();
    for (int i = 0; i < kNumMarkers; ++i) markers[MarkerNames()[i]] = Vec(result.fitted_markers[i]);
    out["fitted_markers_mm"] = markers;
    Json keypoints = Json::object();
    for (int k = 0; k < kNumKeypoints; ++k) keypoints[KeypointNames()[k]] = Vec(result.keypoints[k]);
    out["keypoints_mm"] = keypoints;
    Json tips = Json::object();
    for (Finger f : kAllFingers) {
      const int i = FingerIndex(f);
      tips[FingerName(f)] = result.tip_measured[i] ? Number(result.tip_distance_mm[i]) : Json(nullptr);  // missing: null
    }
    out["tip_distance_mm"] = tips;
    // The tips out of reach (status clamped), by how far, and the fingers no marker informs.
    Json clamped = Json::object();
    Json guessed = Json::array();
    for (Finger f : kAllFingers) {
      const int i = FingerIndex(f);
      if (result.tip_clamped[i]) clamped[FingerName(f)] = Number(result.tip_distance_mm[i]);
      if (result.finger_guessed[i]) guessed.push_back(FingerName(f));
    }
    out["clamped_tips_mm"] = clamped;
    out["guessed_fingers"] = guessed;
    out["error_rate"] = Number(result.error_rate);
    Json steps = Json::array();
    for (size_t k = 0; k < result.error_rate_per_step.size(); ++k) {
      steps.push_back({{"step", k < result.step_names.size() ? result.step_names[k] : ""},
                       {"error_rate", Number(result.error_rate_per_step[k])}});
    }
    out["error_rate_per_step"] = steps;
  }
  out["iterations"] = result.iterations;
  out["converged"] = result.converged;
  // Only with a finger prior: the MAP component (its template index, or null for the uniform one).
  if (result.prior_used) {
    out["finger_prior"] = {{"template", result.prior_template >= 0 ? Json(result.prior_template) : Json(nullptr)}};
  }
  // Only with a pose prior: whether the markers contradicted it, and the gate's statistic.
  if (result.pose_prior_used) {
    out["pose_prior"] = {{"rejected", result.pose_prior_rejected}, {"chi2", Number(result.pose_prior_chi2)}};
  }
  // Only when FitWithRays fitted markers to their one-view camera rays: their names.
  Json on_rays = Json::array();
  for (int i = 0; i < kNumMarkers; ++i) {
    if (result.fitted_to_ray[i]) on_rays.push_back(MarkerNames()[i]);
  }
  if (!on_rays.empty()) out["fitted_to_ray"] = on_rays;
  out["time_us"] = {{"wrist", Number(result.time.wrist_us)},     {"fingers", Number(result.time.fingers_us)},
                    {"thumb", Number(result.time.thumb_us)},     {"refine", Number(result.time.refine_us)},
                    {"total", Number(result.time.total_us)}};
  return out;
}

}  // namespace handfit
