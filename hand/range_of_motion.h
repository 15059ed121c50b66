#pragma once
// A range-of-motion sequence: the poses a subject goes through to calibrate their hand
// (fitter/calibration.h, docs/hands.md "Range of motion"). It starts with the hand held flat, as on
// a table: every finger angle 0 (the flexions at their limit) within a small jitter, the wrist
// still, for `flat_frames` frames (CalibrationOptions::flat_frames tells the calibration so). Then,
// from the open hand, in turn: fingers
// II-V bend at the MP joints only, then at the PIP/DIP joints only, then both (a fist); they spread
// and close. Meanwhile the thumb goes to the corners of its joint ranges (CMC rotation at -15 and
// 60 deg, MP and IP straight or fully bent): a fingertip marker fits any reachable tip, so frames
// at the joint limits are what tells the calibration a finger's lengths. Meanwhile the hand
// turns slowly (up to about 40 deg about each wrist axis) and drifts a little, as a hand held in
// front of a camera does. Each phase eases in and out; a small seeded jitter on every angle keeps
// the frames from lying on one curve.

#include <vector>

#include <Eigen/Geometry>

#include "core/rng.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"

namespace handfit {

struct RangeOfMotionOptions {
  int frames = 200;  // in all, the flat hold included; >= flat_frames + 10
  // The hold: the first flat_frames frames, every reduced finger angle 0 plus a jitter of sd
  // flat_jitter_deg (clamped to the limits, so the flexions lie in [0, ~3 deg]), the wrist at
  // world_from_start. [0, 1000] frames, jitter [0, 5] deg.
  int flat_frames = 10;
  double flat_jitter_deg = 1.0;
  double jitter_deg = 2.0;                                             // sd of the per-frame angle jitter, [0, 10]
  double wrist_turn_deg = 40.0;                                        // amplitude of the turning, [0, 90]
  Eigen::Isometry3d world_from_start = Eigen::Isometry3d::Identity();  // where the hand starts (wrist pose)
  void Check() const;                                                  // throws std::invalid_argument naming the value
};

// `options.frames` poses of `model`, within its limits, seeded.
std::vector<HandPose> RangeOfMotionSequence(const HandModel& model, const RangeOfMotionOptions& options, Rng& rng);

}  // namespace handfit
