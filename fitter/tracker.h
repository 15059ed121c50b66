#pragma once
// Tracking over frames (beyond the paper, whose title names it but whose fits are per frame): each
// frame is fitted by `refined` under a Gaussian prior, the previous frames' estimate (FitOptions::
// pose_prior). The state is an information filter in the 20 reduced parameters: after each fit the
// marker Jacobian adds J^T J / sigma^2 to the prior's information (an iterated EKF update, as the
// MAP is a Gauss-Newton solve); between frames a random walk or a constant velocity (MotionModel)
// moves the estimate and grows its covariance.
// When the markers contradict the prediction (PosePrior::gate_chi2) the frame's plain fit restarts
// the track. SmoothTrack and FixedLagSmoother carry the later frames' information back to earlier
// ones (Rauch-Tung-Striebel). docs/fitter.md, "Tracking", has the method and its limits.

#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"
#include "fitter/fitter.h"
#include "fitter/ray_refine.h"
#include "fitter/refine.h"

namespace handfit {

// How the pose moves between frames:
//   kRandomWalk: the pose's change per frame is Gaussian, sd MotionNoise per parameter;
//   kConstantVelocity: the state holds a velocity too (per frame; the rotation's in body axes), the
//     pose moves by it, and the velocity's change per frame is Gaussian, sd `acceleration` (a
//     discrete white-noise acceleration model);
//   kConstantVelocityWrist: the wrist's six parameters so, the fingers on the random walk.
enum class MotionModel { kRandomWalk, kConstantVelocity, kConstantVelocityWrist };
// "random-walk", "constant-velocity", "constant-velocity-wrist"
std::string MotionModelName(MotionModel model);
MotionModel MotionModelFromName(const std::string& name);  // throws std::invalid_argument naming it

// One standard deviation per frame (random walk: of the pose's change; constant velocity: of the
// velocity's change) for the wrist translation, the wrist rotation about each body axis, and each
// finger parameter.
// The ranges TrackerOptions::Check accepts: translation up to 1000 mm, rotation and finger up to
// 180 deg per frame; marker noise in [kMinMarkerNoiseMm, kMaxMarkerNoiseMm].
inline constexpr double kMinMotionSd = 1e-3;
inline constexpr double kMinMarkerNoiseMm = 0.01;
inline constexpr double kMaxMarkerNoiseMm = 100.0;

struct MotionNoise {
  double translation_mm = 5.0;
  double rotation_deg = 3.0;
  double finger_deg = 5.0;
};

struct TrackerOptions {
  FitOptions fit;                // method refined, no finger or pose prior (the tracker sets the latter)
  double marker_noise_mm = 1.0;  // per-axis sigma of the measured markers, input units
  // The default: measured at least as good as the random walk on the wrist and the finger mean on
  // all three motion generators of the report's tracking section (docs/fitter.md, "Which motion model").
  MotionModel model = MotionModel::kConstantVelocityWrist;
  MotionNoise motion;                      // the parameters on a random walk
  MotionNoise acceleration{0.5, 0.3, 0.5};  // those with a velocity
  double gate_chi2 = 45.3;                 // PosePrior::gate_chi2
  // Observations only (FitWithRays): where a finger no marker informs is left on a frame without a
  // prior; with one, the prior holds it.
  HiddenFingerDefault hidden_finger = HiddenFingerDefault::kInitialPose;
  // Observations only: RayFitOptions::max_point_residual_mm, a ray the points contradict is dropped
  // (the prior holds its finger); unset: kept as FitWithRays' default does.
  std::optional<double> max_point_residual_mm = 1.0;
  // Sets how much `model`'s parameters move per frame: the wrist's translation and rotation and
  // the fingers' angle each in `motion` where they are on a random walk, in `acceleration` where
  // they have a velocity; an unset value keeps what is there. What `handfit fit --track`'s
  // --motion-mm, --motion-rotation-deg and --motion-finger-deg set.
  void SetMotionNoise(std::optional<double> translation_mm, std::optional<double> rotation_deg,
                      std::optional<double> finger_deg);
  void Check() const;                      // throws std::invalid_argument naming the value
};

// The filter's state: the pose's 20 reduced parameters (translation mm, body-frame rotation rad,
// fingers rad), then their velocity per frame (zero rows for those on a random walk).
inline constexpr int kNumTrackState = 2 * kNumReduced;
using TrackStateVector = Eigen::Matrix<double, kNumTrackState, 1>;
using TrackStateMatrix = Eigen::Matrix<double, kNumTrackState, kNumTrackState>;

// What the smoother needs of one tracked frame (HandTracker::Track fills it when the fit did not fail).
struct TrackedFrame {
  bool restarted = true;  // no prior (first frame, after a failure or a rejected prior): a new segment
  HandPose pose;          // the filter's estimate: the frame's fit
  ReducedVector velocity = ReducedVector::Zero();
  TrackStateMatrix covariance = TrackStateMatrix::Zero();  // the filter's, after this frame's markers
  // Unless restarted: this frame's prediction from the previous one, the gain that carries a
  // correction of this frame's state back to the previous frame's, C = P F^T (F P F^T + Q)^-1, and
  // F's velocity coupling (1 for the parameters with a velocity; smoothing needs C F P).
  HandPose predicted_pose;
  ReducedVector predicted_velocity = ReducedVector::Zero();
  TrackStateMatrix gain = TrackStateMatrix::Zero();
  ReducedVector moving = ReducedVector::Zero();
};

class HandTracker {
 public:
  // `fitter` must outlive the tracker. Throws std::invalid_argument for bad options.
  HandTracker(const HandFitter& fitter, const TrackerOptions& options);

  // Fits the next frame. The first frame after construction or Reset(), after a failed fit and
  // after a rejected prior is fitted without a prior (FitResult::pose_prior_used false or
  // pose_prior_rejected true) and starts the track again. When `frame` is not null and the fit
  // did not fail, it receives what the smoother needs of this frame.
  FitResult Track(const MarkerSet& markers, TrackedFrame* frame = nullptr);
  // The same for a stereo frame's observations: triangulated points and the camera rays of markers
  // seen in one view (fitter/ray_refine.h FitWithRays). A ray informs the two directions across it.
  FitResult Track(const MarkerObservations& observations, TrackedFrame* frame = nullptr);
  void Reset();
  bool tracking() const { return estimate_.has_value(); }
  // The filter's covariance of the pose after the last frame, in the state's coordinates and input
  // units (translation mm, the wrist's rotation about its own axes rad, fingers rad). Zero when
  // not tracking.
  ReducedMatrix PoseCovariance() const;

 private:
  struct Prediction {
    HandPose pose;
    TrackStateMatrix covariance;  // of the whole state
    ReducedMatrix information;    // the inverse of its pose block: the frame's prior
  };
  // `targets`: how the fit weighs each marker (fitter/ray_refine.h): a point, a ray, or unused.
  using FitUnderPrior = std::function<FitResult(const FitOptions& options)>;
  FitResult Step(const FitUnderPrior& fit, MarkerTargets targets, TrackedFrame* frame);
  void RecordPrediction(const Prediction& prediction, TrackedFrame* frame) const;
  static void DropRaysTheFitDropped(const FitResult& fit, MarkerTargets* targets);
  ReducedVector Moving() const;
  TrackStateMatrix Transition() const;
  ReducedMatrix MarkerInformation(const FitResult& fit, const MarkerTargets& targets) const;
  Prediction Predict() const;
  // `prediction`: the frame's prior, or null when the frame restarts the track.
  void Update(const FitResult& fit, const MarkerTargets& targets, const Prediction* prediction);

  const HandFitter* fitter_;
  TrackerOptions options_;
  std::optional<HandPose> estimate_;
  ReducedVector velocity_ = ReducedVector::Zero();
  TrackStateMatrix covariance_ = TrackStateMatrix::Zero();
};

// Fixed-interval smoothing of one track segment (frames[0] may restart it, no later one does):
// each frame's pose given every frame of the segment, before and after it. The poses are the
// filter's, corrected backwards by each frame's gain; finger parameters are kept within their
// limits. With `pose_covariances`, it also receives each frame's smoothed pose covariance,
// P + C (P_next^s - P_next^-) C^T (PoseCovariance's coordinates; never above the filter's).
// Throws std::invalid_argument for an empty list or a restart after the first frame.
std::vector<HandPose> SmoothTrack(const HandModel& model, const std::vector<TrackedFrame>& frames,
                                  std::vector<ReducedMatrix>* pose_covariances = nullptr);

// Fixed-lag smoothing of a stream of tracked frames: a frame's pose is given the `lag` frames
// after it (and every frame before), so it comes out `lag` frames late; a restart or Flush()
// releases the pending frames of the segment that ended, smoothed over what it has.
class FixedLagSmoother {
 public:
  // lag >= 1; the model must outlive it. `with_covariance`: each release also carries its smoothed
  // pose covariance (three 40 x 40 products per frame of the window: lag 5 costs about 100 us more
  // per release, fitter_bench Track/*/lag_5_sd).
  FixedLagSmoother(const HandModel& model, int lag, bool with_covariance = false);

  struct Released {
    HandPose pose;     // smoothed
    int later_frames;  // how many frames after it the smoothing used: `lag`, fewer at a segment's end
    ReducedMatrix pose_covariance = ReducedMatrix::Zero();  // with_covariance: as SmoothTrack's
  };
  // The released frames, oldest first, in the order their frames were added.
  std::vector<Released> Add(const TrackedFrame& frame);
  std::vector<Released> Flush();  // at the end of the stream, or before a frame without a fit
  int pending() const { return static_cast<int>(window_.size()); }

 private:
  const HandModel* model_;
  int lag_;
  bool with_covariance_;
  std::deque<TrackedFrame> window_;
};

// `fit` with its pose replaced by the smoothed `pose` and what follows from the pose recomputed
// against the frame's `markers`: fitted markers, keypoints, tip distances, E. The message says so.
FitResult WithSmoothedPose(const HandModel& model, FitResult fit, const HandPose& pose, const MarkerSet& markers);

// The standard deviations of a pose covariance (PoseCovariance, SmoothTrack) as JSON:
//   {"wrist_translation_mm": [x, y, z], "wrist_rotation_deg": [about the wrist's x, y, z axes],
//    "angles_deg": {"thumb_cmc_rot": sd, ... the 14 free finger angles}}
// The dependent DIP angles are 2/3 of their PIP's and not listed.
Json PoseSdToJson(const ReducedMatrix& pose_covariance);

}  // namespace handfit
