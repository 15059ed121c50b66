#pragma once
// Analysis by synthesis with the hand's silhouette (beyond the paper; docs/silhouette.md).
//
// The markers fix each finger's tip, but one tip per finger leaves the MCP/PIP split poorly
// conditioned (a nearly straight finger bends at MCP or at PIP for almost the same tip), and a
// finger whose tip is hidden in both views has no data at all. The images hold the finger
// outlines: this refinement renders the model's label mask (the procedural mesh the scene is
// rendered with, hand/hand_mesh.h) at a candidate pose, in a crop around the hand at reduced
// resolution, in both views, and compares it with the hand segmented from the RGB images
// (silhouette/hand_segmentation.h). The cost is
//
//   J(pose) = sum_i |W_i (site_i - target_i)|^2 / marker_sigma^2          (markers, as FitWithRays)
//           + silhouette_weight * sum_views C(view)                          (silhouette)
//           + visibility_weight * sum_views sum_{m not detected in the view}
//                 max(0, model's visible area of marker m - visibility_min_area_px)  (visibility)
//
//   C = sum_p model(p) (1 - cov(p)) max(1, D_seg(p)) + sum_p (1 - model(p)) cov(p) max(1, D_model(p))
//
// with cov the segmented hand's coverage of the (reduced) pixel, D_seg the distance (reduced px)
// to the nearest segmented pixel and D_model the distance to the nearest rendered model pixel: a
// chamfer-weighted XOR, smoother than the XOR count since a finger rendered far from the
// segmented one costs more than one rendered next to it.
//
// Optimiser: per finger (thumb cmc_rot/mcp_flex/ip, index abd/mcp/pip, middle mcp/pip, ring and
// little abd/mcp/pip; the wrist is kept), a pattern search along the eigenvectors of the marker
// term's Hessian over that finger's parameters (weakest first; directions the markers determine
// to better than `min_direction_sigma_deg` are skipped), steps `steps_deg` on each, within the
// joint limits; `sweeps` passes over the fingers; the last step of a found finger at
// `final_step_scale`. A finger whose tip marker has neither a point nor a ray first gets the
// posterior mean of its parameters under a uniform prior within the joint limits (a Halton
// sample set scored by J, weights exp(-(J - J_min) / T)), then the search. Deterministic.
// Markers stay the primary data: along well-determined directions the marker term dominates.

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/image.h"
#include "core/marker_set.h"
#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "hand/hand_model.h"
#include "renderer/renderer.h"

namespace handfit {

// One view of the frame: its camera, where it sits relative to the observations' frame (the
// frame of the markers and of the fitted pose; camera 1 for a stereo frame: identity for the
// left view, Cam2FromCam1 for the right) and the segmented hand (SegmentHand, full resolution,
// nonzero = hand).
struct SilhouetteView {
  CameraIntrinsics camera;
  Eigen::Isometry3d cam_from_frame = Eigen::Isometry3d::Identity();
  ImageGray8 hand_mask;
  // Which markers the detector found in this view (any candidate of that colour, paired or not;
  // e.g. `StereoMarkers::left.markers[m].Found()`). A marker it did not find must not show in
  // the model's view (the visibility term below). nullopt: unknown, no visibility term.
  std::optional<std::array<bool, kNumMarkers>> markers_detected;
};

struct SilhouetteOptions {
  double scale = 0.5;       // rendering / comparison resolution: 1, 0.5 or 0.25 of the image
  // Resolution of the last (smallest) step for fingers whose tip was found (the directions are
  // searched with the other steps first, then all with the last step); = scale: one resolution.
  // Seed 2, full e2e_accuracy (docs/silhouette.md): 1.0 took found fingers 0.489 -> 0.457 deg.
  double final_step_scale = 1.0;
  int margin_px = 24;       // crop = segmented hand's bounding box + margin (full-res px)
  // Tuned on the quick e2e_accuracy run (seed 1, report's rig; docs/silhouette.md): 0.1 / 0.15 /
  // 0.2 / 0.25 / 0.3 mm gave 0.87 / 0.81 / 0.76 / 0.73 / 1.15 deg; 0.2 keeps E below 0.002.
  double marker_sigma_mm = 0.2;
  double silhouette_weight = 1.0;  // per reduced pixel x distance
  std::vector<double> steps_deg = {3.0, 1.0, 0.3};
  // A finger with neither a point nor a ray for its tip: larger steps (the start can be far off).
  std::vector<double> hidden_steps_deg = {12.0, 4.0, 1.5};
  int sweeps = 2;  // seed 2: 2 instead of 1 took found fingers 0.457 -> 0.429 deg (1.5x the renders)
  int hidden_sweeps = 3;
  double min_direction_sigma_deg = 0.3;  // skip directions the markers fix better than this
  bool refine_thumb = true;
  // Visibility: per reduced pixel of an undetected marker shown beyond the area (full-res px;
  // the detector's minimum blob area is 8). 0 disables the term.
  double visibility_weight = 2.0;
  double visibility_min_area_px = 8.0;
  // Hidden fingers (tip with neither point nor ray): samples of the posterior mean (0: start
  // from the FitWithRays pose) and the temperature T of its weights exp(-(J - J_min) / T).
  // Seed 2: 64 / 128 / 256 samples took hidden fingers 9.4 -> 3.2 / 1.8 / 1.6 deg; T 5-80 alike.
  int hidden_prior_samples = 256;
  double hidden_prior_temperature = 20.0;
  // Fingers whose tip is a ray only (seen in one view; not the middle finger, whose two
  // parameters the ray fixes): the ray leaves one free angle. Samples of the MCP flexion
  // (stratified over its range), the finger's other two parameters solved onto the ray
  // (Gauss-Newton on the marker term), weighted as above; the start is the weighted mean of the
  // MCP flexion with the other two solved again. 0: start from the FitWithRays pose.
  // Seed 2, full e2e_accuracy: 32 took found fingers 0.429 -> 0.413 deg (+1 render pair / frame).
  int ray_prior_samples = 32;
  void Check() const;  // throws std::invalid_argument naming the value
};

struct SilhouetteFit {
  FitResult fit;  // the refined fit (status/message of the start, the message extended)
  double cost_start = 0, cost_end = 0;              // J
  double silhouette_start = 0, silhouette_end = 0;  // sum of C over the views
  int evaluations = 0;                              // renders of the pair of views
  double visibility_start = 0, visibility_end = 0;  // the visibility term (unweighted)
  double seconds = 0;
};

class SilhouetteRefiner {
 public:
  // Builds the procedural mesh of `model` (as scenes/render_scene.cc does for the procedural
  // scenes; marker radius `marker_radius_mm`) and renders with `renderer` (label mask only).
  // The renderer must outlive the refiner and be used on the calling thread.
  SilhouetteRefiner(const HandModel& model, Renderer& renderer, double marker_radius_mm = 5.0);
  ~SilhouetteRefiner();
  SilhouetteRefiner(const SilhouetteRefiner&) = delete;
  SilhouetteRefiner& operator=(const SilhouetteRefiner&) = delete;

  // Refines `start` (a FitWithRays result in the observations' frame, not failed). Throws
  // std::invalid_argument for a failed start, a hand scale other than the model's, no views,
  // an empty or wrongly sized mask, a mask with no hand pixel, or bad options.
  SilhouetteFit Refine(const FitResult& start, const MarkerObservations& observations,
                       const std::vector<SilhouetteView>& views, const SilhouetteOptions& options = {}) const;

  // The silhouette term (sum of C over the views) of `pose` (27 DOF, observations' frame):
  // for tests and diagnostics. Same errors as Refine.
  double SilhouetteCost(const HandPose& pose, const std::vector<SilhouetteView>& views,
                        const SilhouetteOptions& options = {}) const;

  // The visibility term (unweighted: reduced px beyond the minimum area, summed over the views'
  // undetected markers) of `pose`; 0 for views without markers_detected. Same errors as Refine.
  double VisibilityCost(const HandPose& pose, const std::vector<SilhouetteView>& views,
                        const SilhouetteOptions& options = {}) const;

  const HandModel& model() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handfit
