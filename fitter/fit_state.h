#pragma once
// The working state HandFitter::Fit passes between its phases (fitter/fitter.cc): the measured
// markers in the fitter's working frame, the log of adjustment steps behind E(j) (Eq. 20), and the
// outcome of the finger and thumb phases for one wrist candidate. Internal to handfit_fitter: the
// phases are fitter/wrist_fit.h, fitter/finger_fit.h and fitter/refined_fit.h.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/palette.h"
#include "fitter/fitter.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"

namespace handfit::internal {

inline constexpr std::array<Finger, 4> kFingersIIToV = {Finger::kIndex, Finger::kMiddle, Finger::kRing,
                                                        Finger::kLittle};
// The marker id (c-g) of finger f's tip.
constexpr int TipMarkerOf(Finger f) { return kThumbTip + FingerIndex(f); }

// The markers as the fit sees them: the input divided by the hand scale (a model scaled by s fits
// markers / s with the same angles).
struct Measured {
  std::array<Eigen::Vector3d, kNumMarkers> p{};  // working frame (input / hand_scale), mm
  std::array<bool, kNumMarkers> present{};
};

// The recorded adjustment steps: each one's name and the pose after it (E computed at the end).
struct StepLog {
  std::vector<const char*> names;  // string literals
  std::vector<ReducedPose> poses;
  void Add(const char* name, const ReducedPose& pose) {
    names.push_back(name);
    poses.push_back(pose);
  }
  void Append(const StepLog& other) {
    names.insert(names.end(), other.names.begin(), other.names.end());
    poses.insert(poses.end(), other.poses.begin(), other.poses.end());
  }
};

// Outcome of the fingers + thumb phases for one wrist candidate.
struct LimbFit {
  ReducedPose pose;
  std::array<bool, kNumFingers> clamped{};
  double tip_residual_mm = 0.0;  // sum of planar/3-D residuals of the IK (0 for reachable tips)
  StepLog log;
};

// Writes the wrist (world_from_wrist rotation as Euler XYZ, translation t in mm) into `pose`.
void SetWrist(const Eigen::Matrix3d& world_from_wrist_rot, const Eigen::Vector3d& t, ReducedPose* pose);

// The rotation of `pose`'s wrist (world from wrist) and its translation (mm).
Eigen::Matrix3d WristRotationOf(const ReducedPose& pose);
Eigen::Vector3d WristTranslationOf(const ReducedPose& pose);

// §4.3: the fingers' initial pose, II-IV bent (flexion 30 deg, PIP 45 deg), the rest at 0 within
// the limits; the wrist (zero here) is set by the fit.
ReducedPose InitialPose(const std::array<JointLimit, kNumReduced>& limits);

// Whether a parameter of finger f (abduction, flexion or PIP) is at one of its joint limits.
bool FingerAtLimit(const ReducedPose& pose, const std::array<JointLimit, kNumReduced>& limits, Finger f);

// The message part of status `clamped`: "tip out of reach, clamped: index 7.3 mm (missed by more than
// 3 mm) - " and what to try (options say whether the hand scale was fitted). Distances in input units.
std::string ClampedTipsNote(const std::array<bool, kNumFingers>& clamped,
                            const std::array<double, kNumFingers>& missed_by_mm, const FitOptions& options);

// Rotation by `angle` (rad) about the unit vector `axis`.
inline Eigen::Matrix3d AxisRotation(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

}  // namespace handfit::internal
