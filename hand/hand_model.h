#pragma once
// The 27-DOF hand model of Lien & Huang (1998) §2.1: a rigid palm and one Denavit-Hartenberg
// chain per finger (Eq. 1-4), with joint limits and the paper's joint-angle constraints.
//
// Wrist frame W (right hand): origin at the wrist joint centre; x distal (towards the middle
// finger's MP joint), y volar (out of the palm), z = x cross y, which points radially (towards
// the thumb) for a right hand. All lengths mm, angles rad.
//
// D-H convention (standard, as the paper's A matrices in §3.2.2.5):
//   A = Rot_z(theta) * Trans_z(d) * Trans_x(a) * Rot_x(alpha),  theta = theta_offset + q[dof].
// Every finger has five rows:
//   fingers II-V: metacarpal (fixed, a = metacarpal length, alpha = +90 deg), mcp_abd (alpha =
//                 -90 deg), mcp_flex (a = proximal), pip (a = middle), dip (a = distal phalanx);
//   thumb:        cmc_rot (theta0, alpha0 = +90 deg), cmc_flex (theta1, a = metacarpal,
//                 alpha = -90 deg), mcp_abd (alpha = -90 deg), mcp_flex (a = proximal),
//                 ip (a = distal phalanx).
// After each finger's MP abduction row the frame has x along the finger, y towards the palm
// side of the finger and z the flexion axis: the finger flexes in its x-y plane.
//
// A left hand (Side::kLeft) is the right hand's mirror image through W's x-y plane
// (hand/handedness.h): the same shape, pose vector and joint limits, every fixed transform and
// D-H row conjugated by the mirror (alpha and d negated, base frames and marker sites mirrored), so
// forward kinematics needs no special case and every frame stays a proper rigid transform.

#include <array>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hand/hand_shape.h"
#include "hand/handedness.h"
#include "hand/joints.h"

namespace handfit {

// Hand size on top of a shape (hand/hand_shape.h): the paper's main open problem (§5) is a
// first-class parameter. Palm geometry and the marker sites are multiplied by `uniform`, each
// finger's phalanges by `uniform * finger[f]`. The fitter estimates `uniform` from the markers
// (fitter/fitter.h, FitOptions::auto_hand_scale); a subject's own shape is calibrated instead
// (fitter/calibration.h).
struct HandScale {
  double uniform = 1.0;
  std::array<double, kNumFingers> finger = {1, 1, 1, 1, 1};  // thumb, index, middle, ring, little
  void Check() const;  // throws std::invalid_argument unless every factor is in [0.5, 2]
};

struct DhRow {
  double a_mm = 0.0;
  double alpha_rad = 0.0;
  double d_mm = 0.0;
  double theta_offset_rad = 0.0;
  int dof = -1;  // index into the pose vector, or -1 for a fixed row
};

// Evaluates one D-H row: Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha).
Eigen::Isometry3d DhTransform(const DhRow& row, double theta_rad);

struct JointLimit {
  double lower = 0.0;
  double upper = 0.0;
};

// The paper's constraints (§2.1, Eq. 18), which define the reduced parameterisation:
//   theta4 = 2/3 theta3 for fingers II-V;  middle MP abduction = 0;
//   thumb theta1 = m theta0 + b (Eq. 18, m = -0.643, b = 45 deg);
//   thumb MP abduction = thumb theta0 / 7.5 (constraint 5, theta^y_2 = theta^y_1 / 7.5, reading
//   the M joint's large rotation theta0 as its y-rotation).
// Constraint 4 (theta^z_2 = 2 theta^z_1 - pi/6) is not applied: with Eq. 18 it would leave the
// thumb with two DOF for a 3-D tip (docs/method.md).
struct HandConstraints {
  double dip_from_pip = 2.0 / 3.0;
  double thumb_cmc_slope = -0.643;
  double thumb_cmc_intercept_rad = 0.7853981633974483;  // 45 deg
  double thumb_mcp_abd_from_cmc_rot = 1.0 / 7.5;
};

class HandModel {
 public:
  // The default adult right hand (HandShape::Default()) at the given scale.
  explicit HandModel(const HandScale& scale = HandScale());
  // `shape` (checked: HandShape::Check) at `scale`, as a right hand or as its mirror image
  // (hand/handedness.h). Throws std::invalid_argument naming the bad field.
  explicit HandModel(const HandShape& shape, const HandScale& scale = HandScale(), Side side = Side::kRight);

  const HandShape& shape() const { return shape_; }  // unscaled
  const HandScale& scale() const { return scale_; }
  Side side() const { return side_; }
  // The same hand (shape and scale) on `side`; `*this` when it is already that side.
  HandModel OnSide(Side side) const;
  const HandConstraints& constraints() const { return constraints_; }
  const JointLimit& limit(int dof) const { return limits_[dof]; }
  const std::array<JointLimit, kNumDofs>& limits() const { return limits_; }

  // Fixed transform from the wrist frame to finger f's base frame (its joint 1).
  const Eigen::Isometry3d& WristFromBase(Finger f) const { return wrist_from_base_[FingerIndex(f)]; }
  const std::array<DhRow, kRowsPerFinger>& Rows(Finger f) const { return rows_[FingerIndex(f)]; }
  // Parent frame of every kinematic frame (-1 for the wrist); parent[i] < i.
  int Parent(int frame) const { return parent_[frame]; }

  // Straight MP-to-tip length l_i of Eq. (20), mm (scaled).
  double FingerLengthMm(Finger f) const;
  // Phalanx lengths from the MP joint outwards (fingers: 3, thumb: 2 then 0), mm.
  std::array<double, 3> PhalanxLengthsMm(Finger f) const;
  // The same chain ending at the tip marker site: the distal link (fingers: [2], thumb: [1])
  // lengthened by TipMarkerOffsetMm(), mm. The planar chain of a tip marker.
  std::array<double, 3> MarkerChainLengthsMm(Finger f) const;
  // Distance of the tip marker site c-g beyond the tip keypoint along the distal phalanx, mm
  // (HandShape::tip_marker_offset_mm x scale().uniform).
  double TipMarkerOffsetMm() const { return tip_marker_offset_mm_; }
  double MetacarpalLengthMm(Finger f) const;

  const Eigen::Vector3d& WristMarkerInWrist() const { return wrist_marker_in_wrist_; }
  const Eigen::Vector3d& PalmMarkerInWrist() const { return palm_marker_in_wrist_; }

 private:
  void MirrorToLeft();  // conjugates every fixed transform and D-H row by the mirror

  HandShape shape_;
  HandScale scale_;
  Side side_ = Side::kRight;
  HandConstraints constraints_;
  std::array<JointLimit, kNumDofs> limits_{};
  std::array<Eigen::Isometry3d, kNumFingers> wrist_from_base_;
  std::array<std::array<DhRow, kRowsPerFinger>, kNumFingers> rows_{};
  std::array<int, kNumFrames> parent_{};
  Eigen::Vector3d wrist_marker_in_wrist_;
  Eigen::Vector3d palm_marker_in_wrist_;
  double tip_marker_offset_mm_ = 0.0;
};

}  // namespace handfit
