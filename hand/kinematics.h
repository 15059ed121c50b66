#pragma once
// Forward kinematics of the hand model: every frame, the 21 keypoints and the 7 marker sites.
// One loop over frames in topological order: world_from_frame[i] =
// world_from_frame[parent[i]] * parent_from_frame[i] (Eq. 2, 4 and 11).

#include <array>

#include <Eigen/Geometry>

#include "core/palette.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"

namespace handfit {

struct HandKinematics {
  std::array<Eigen::Isometry3d, kNumFrames> world_from_frame;  // frame 0 = wrist
  std::array<Eigen::Vector3d, kNumKeypoints> keypoints;         // world, mm
  std::array<Eigen::Vector3d, kNumMarkers> markers;             // marker sites, world, mm

  const Eigen::Isometry3d& WorldFromWrist() const { return world_from_frame[0]; }
  const Eigen::Isometry3d& WorldFromFrame(Finger f, int k) const { return world_from_frame[FrameIndex(f, k)]; }
};

// Parent-from-frame transform of frame `frame` (> 0) under `pose`: the fixed base transform
// for a finger's base frame, the D-H row otherwise.
Eigen::Isometry3d ParentFromFrame(const HandModel& model, const HandPose& pose, int frame);

HandKinematics ForwardKinematics(const HandModel& model, const HandPose& pose);

// Marker sites only: a (wrist surface), b (palm surface), c-g (fingertips), world frame, mm.
// Marker site c-g of finger f is the tip keypoint moved HandModel::TipMarkerOffsetMm() further
// along the distal phalanx (the x axis of the finger's tip frame): the centre of a marker ball
// sitting on the end of the fingertip.
std::array<Eigen::Vector3d, kNumMarkers> MarkerSites(const HandKinematics& kinematics, const HandModel& model);

// Fingertip of finger f in its MP frame (MpFrame(f)) as a function of the flexion angles only:
// the planar chain of Eq. (17). For fingers II-V `flex` = (mcp_flex, pip, dip); for the thumb
// (mcp_flex, ip, unused). The result lies in the MP frame's x-y plane.
Eigen::Vector3d TipInMpFrame(const HandModel& model, Finger f, const std::array<double, 3>& flex_rad);

// The tip marker site (c-g) of finger f in its MP frame: the same planar chain with the distal
// link lengthened by the marker offset (HandModel::MarkerChainLengthsMm). The fitter's chain.
Eigen::Vector3d TipMarkerInMpFrame(const HandModel& model, Finger f, const std::array<double, 3>& flex_rad);

}  // namespace handfit
