#pragma once
// Fixture factories for the fitter tests: random valid poses and their markers.

#include <cmath>

#include <Eigen/Geometry>

#include "core/marker_set.h"
#include "core/rng.h"
#include "core/units.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"
#include "hand/kinematics.h"

namespace handfit::testing {

// A uniformly random rotation (quaternion from four normals) and a translation in a 1 m cube.
inline Eigen::Isometry3d RandomWorldFromWrist(Rng& rng) {
  Eigen::Quaterniond q(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng), StandardNormal(rng));
  q.normalize();
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = q.toRotationMatrix();
  x.translation() = Eigen::Vector3d(UniformReal(rng, -500, 500), UniformReal(rng, -500, 500), UniformReal(rng, -500, 500));
  return x;
}

// SampleFingerPose (uniform within the limits) plus a random wrist.
inline HandPose RandomPose(const HandModel& model, Rng& rng) {
  HandPose pose = SampleFingerPose(model, rng);
  pose.SetWorldFromWrist(RandomWorldFromWrist(rng));
  return pose;
}

inline MarkerSet MarkersOf(const HandModel& model, const HandPose& pose) {
  const HandKinematics kin = ForwardKinematics(model, pose);
  MarkerSet m;
  for (int i = 0; i < kNumMarkers; ++i) m.position_mm[i] = kin.markers[i];
  return m;
}

// Uniform noise in [-level, level] mm on each axis of each marker (paper §3.3).
inline MarkerSet AddUniformNoise(const MarkerSet& clean, double level_mm, Rng& rng) {
  MarkerSet m = clean;
  for (auto& p : m.position_mm) {
    if (!p) continue;
    for (int c = 0; c < 3; ++c) (*p)[c] += UniformReal(rng, -level_mm, level_mm);
  }
  return m;
}

// Rotation angle between two wrist orientations, rad.
inline double WristRotationErrorRad(const HandPose& a, const HandPose& b) {
  const Eigen::Matrix3d d = a.WorldFromWrist().linear().transpose() * b.WorldFromWrist().linear();
  return Eigen::AngleAxisd(d).angle();
}

// Largest finger-angle error (all 21 finger DOF), rad.
inline double MaxFingerAngleErrorRad(const HandPose& a, const HandPose& b) {
  double worst = 0.0;
  for (int dof = kThumbCmcRot; dof < kNumDofs; ++dof) worst = std::max(worst, std::abs(a[dof] - b[dof]));
  return worst;
}

}  // namespace handfit::testing
