#include "hand/kinematics.h"

#include <cmath>

namespace handfit {

Eigen::Isometry3d ParentFromFrame(const HandModel& model, const HandPose& pose, int frame) {
  const int local = frame - 1;
  const Finger f = static_cast<Finger>(local / kFramesPerFinger);
  const int k = local % kFramesPerFinger;
  if (k == 0) return model.WristFromBase(f);
  const DhRow& row = model.Rows(f)[k - 1];
  const double q = row.dof >= 0 ? pose[row.dof] : 0.0;
  return DhTransform(row, row.theta_offset_rad + q);
}

HandKinematics ForwardKinematics(const HandModel& model, const HandPose& pose) {
  HandKinematics kin;
  kin.world_from_frame[0] = pose.WorldFromWrist();
  for (int i = 1; i < kNumFrames; ++i) {
    kin.world_from_frame[i] = kin.world_from_frame[model.Parent(i)] * ParentFromFrame(model, pose, i);
  }
  auto origin = [&kin](Finger f, int k) -> Eigen::Vector3d { return kin.WorldFromFrame(f, k).translation(); };
  kin.keypoints[0] = kin.world_from_frame[0].translation();
  // Thumb frames: 0 base (CMC), 2 MCP, 4 IP, 5 tip. Fingers: 1 MCP, 3 PIP, 4 DIP, 5 tip.
  kin.keypoints[1] = origin(Finger::kThumb, 0);
  kin.keypoints[2] = origin(Finger::kThumb, 2);
  kin.keypoints[3] = origin(Finger::kThumb, 4);
  kin.keypoints[4] = origin(Finger::kThumb, 5);
  for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle}) {
    const int first = 1 + 4 * FingerIndex(f);
    kin.keypoints[first] = origin(f, 1);
    kin.keypoints[first + 1] = origin(f, 3);
    kin.keypoints[first + 2] = origin(f, 4);
    kin.keypoints[first + 3] = origin(f, 5);
  }
  kin.markers = MarkerSites(kin, model);
  return kin;
}

std::array<Eigen::Vector3d, kNumMarkers> MarkerSites(const HandKinematics& kin, const HandModel& model) {
  std::array<Eigen::Vector3d, kNumMarkers> markers;
  markers[kWristMarker] = kin.WorldFromWrist() * model.WristMarkerInWrist();
  markers[kPalmMarker] = kin.WorldFromWrist() * model.PalmMarkerInWrist();
  const Eigen::Vector3d offset(model.TipMarkerOffsetMm(), 0.0, 0.0);
  for (Finger f : kAllFingers) {
    markers[kThumbTip + FingerIndex(f)] = kin.WorldFromFrame(f, kFramesPerFinger - 1) * offset;
  }
  return markers;
}

namespace {

Eigen::Vector3d PlanarChainTip(const std::array<double, 3>& len, const std::array<double, 3>& flex_rad) {
  double angle = 0.0;
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();
  for (int j = 0; j < 3; ++j) {
    angle += flex_rad[j];
    tip += len[j] * Eigen::Vector3d(std::cos(angle), std::sin(angle), 0.0);
  }
  return tip;
}

}  // namespace

Eigen::Vector3d TipInMpFrame(const HandModel& model, Finger f, const std::array<double, 3>& flex_rad) {
  return PlanarChainTip(model.PhalanxLengthsMm(f), flex_rad);
}

Eigen::Vector3d TipMarkerInMpFrame(const HandModel& model, Finger f, const std::array<double, 3>& flex_rad) {
  return PlanarChainTip(model.MarkerChainLengthsMm(f), flex_rad);
}

}  // namespace handfit
