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

#include <array>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hand/joints.h"

namespace handfit {

// Hand size: the paper's main open problem (§5) is a first-class parameter. Palm geometry is
// multiplied by `uniform`, each finger's phalanges by `uniform * finger[f]`.
struct HandScale {
  double uniform = 1.0;
  std::array<double, kNumFingers> finger = {1, 1, 1, 1, 1};  // thumb, index, middle, ring, little
  void Check() const;  // throws std::invalid_argument unless every factor is in [0.5, 2]
};

// The default dimensions (mm). Straight-finger MP-to-tip lengths are the paper's Appendix A
// (thumb 60, index 88, middle 103.9, ring 93, little 77); phalanx proportions are
// proximal:middle:distal = 0.50:0.30:0.20 (fingers II-V) and proximal:distal = 0.55:0.45
// (thumb). Palm points are in the wrist frame W. docs/conventions.md tabulates them.
struct HandDimensions {
  std::array<double, kNumFingers> mp_to_tip_mm = {60.0, 88.0, 103.9, 93.0, 77.0};
  std::array<Eigen::Vector3d, kNumFingers> cmc_in_wrist = {
      Eigen::Vector3d(24, 6, 20), Eigen::Vector3d(8, 0, 14), Eigen::Vector3d(8, 0, 0),
      Eigen::Vector3d(8, 0, -12), Eigen::Vector3d(8, 0, -22)};
  // MP joints of fingers II-V (thumb entry unused: its MP follows from the thumb chain).
  std::array<Eigen::Vector3d, kNumFingers> mcp_in_wrist = {
      Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(90, 0, 22), Eigen::Vector3d(94, 0, 0),
      Eigen::Vector3d(89, 0, -19), Eigen::Vector3d(80, 0, -36)};
  double thumb_metacarpal_mm = 46.0;
  // Thumb base frame: x at -10 deg, z at +80 deg from W's x axis in the palm plane, y volar.
  double thumb_base_yaw_rad = -0.17453292519943295;
  // Surface marker sites in W: a on the volar wrist surface, b on the volar palm surface.
  Eigen::Vector3d wrist_marker_in_wrist = Eigen::Vector3d(0, 14, 0);
  Eigen::Vector3d palm_marker_in_wrist = Eigen::Vector3d(50, 14, -2);
  // Fingertip marker sites c-g: the centre of a marker ball sitting on the end of the
  // fingertip, `tip_marker_offset_mm` beyond the tip keypoint along the distal phalanx (the
  // default is the default marker radius, 5 mm, so the 5 mm ball touches the fingertip).
  // Scaled by HandScale::uniform like every other site (not by the per-finger factors);
  // docs/conventions.md explains why.
  double tip_marker_offset_mm = 5.0;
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
  // The default adult right hand at the given scale.
  explicit HandModel(const HandScale& scale = HandScale(), const HandDimensions& dims = HandDimensions());

  const HandScale& scale() const { return scale_; }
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
  // (HandDimensions::tip_marker_offset_mm x scale().uniform).
  double TipMarkerOffsetMm() const { return tip_marker_offset_mm_; }
  double MetacarpalLengthMm(Finger f) const;

  const Eigen::Vector3d& WristMarkerInWrist() const { return wrist_marker_in_wrist_; }
  const Eigen::Vector3d& PalmMarkerInWrist() const { return palm_marker_in_wrist_; }

 private:
  HandScale scale_;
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
