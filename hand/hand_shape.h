#pragma once
// A hand's shape: every dimension of the kinematic model (hand/hand_model.h), the palm's outer size
// for the mesh (hand/hand_mesh.h) and the marker sites. One struct for the default hand, a sampled
// hand (hand/hand_shape_sampler.h), a hand file (hand/hand_file.h) and a calibrated subject
// (fitter/calibration.h). docs/conventions.md, "Hand shape", tabulates the fields.
//
// Frame: the right hand's wrist frame W (hand/hand_model.h), mm. A left hand is the mirror image
// of the same shape (hand/handedness.h), so a shape has no side. W is defined by the hand itself:
// x points from the wrist joint to the middle finger's MP joint (whose y and z are therefore 0),
// and the index finger's MP joint lies in W's x-z plane (its y is 0); HandShape::Check enforces
// both. That removes the frame's freedom from the shape, so two shapes that differ are different
// hands.

#include <array>
#include <string>

#include <Eigen/Core>

#include "hand/joints.h"

namespace handfit {

struct HandShape {
  // Phalanx lengths, joint centre to joint centre, the last one to the tip keypoint, mm:
  //   thumb: metacarpal (CMC to MCP), proximal (MCP to IP), distal (IP to tip);
  //   fingers II-V: proximal (MCP to PIP), middle (PIP to DIP), distal (DIP to tip).
  std::array<std::array<double, 3>, kNumFingers> phalanx_mm{};
  // Carpometacarpal points (the paper's joint 1) in W. Fingers II-V: the metacarpal runs from
  // here to the MP joint; thumb: the origin of its CMC joint.
  std::array<Eigen::Vector3d, kNumFingers> cmc_in_wrist{};
  // MP joints of fingers II-V in W; the thumb entry is unused (its MP joint follows from its chain)
  // and must be 0.
  std::array<Eigen::Vector3d, kNumFingers> mcp_in_wrist{};
  // Direction of the thumb's base frame in W's palm (x-z) plane: x at this yaw from W's x axis.
  double thumb_base_yaw_deg = 0.0;
  // Outer size of the palm surface (mesh only; no marker sees it): breadth across the MP joints and
  // length from the wrist joint to the palm's distal edge, mm.
  double palm_width_mm = 0.0;
  double palm_length_mm = 0.0;
  // Marker sites a (volar wrist surface) and b (volar palm centre) in W, mm.
  Eigen::Vector3d wrist_marker_in_wrist = Eigen::Vector3d::Zero();
  Eigen::Vector3d palm_marker_in_wrist = Eigen::Vector3d::Zero();
  // Fingertip marker sites c-g: the centre of a marker ball on the end of the fingertip, this far
  // beyond the tip keypoint along the distal phalanx, mm (the default marker radius).
  double tip_marker_offset_mm = 0.0;

  // The project's default hand, as the fitter has always used it: the paper's Appendix A
  // MP-to-tip lengths split 0.50 : 0.30 : 0.20 (fingers II-V) and 0.55 : 0.45 (thumb), the palm of
  // docs/conventions.md. assets/hands/default.json holds the same numbers.
  static HandShape Default();

  // Straight length of finger f from its MP joint to the tip keypoint (fingers II-V: the three
  // phalanges; thumb: proximal + distal), mm.
  double FingerLengthMm(Finger f) const;

  // Throws std::invalid_argument naming the field, its value and the admissible range (ranges in
  // docs/conventions.md: wide enough for any adult hand, narrow enough to catch a file in cm or m,
  // a swapped coordinate or a hand whose mesh would fold), or the frame rule the field breaks.
  void Check() const;
};

bool operator==(const HandShape& a, const HandShape& b);

// Every free dimension of a shape as one vector, in this order (docs/hands.md, "Shape vector"):
//   0-14   phalanges: thumb metacarpal, proximal, distal; index proximal, middle, distal; middle,
//          ring, little likewise (mm)
//   15-29  CMC points thumb .. little, x y z each (mm)
//   30-38  MP joints: index x z, middle x, ring x y z, little x y z (mm; the frame's zeros left out)
//   39     thumb base yaw (deg)
//   40-41  palm width, palm length (mm)
//   42-47  marker sites a (x y z) and b (x y z) (mm)
//   48     tip marker offset (mm)
inline constexpr int kNumShapeDims = 49;
using ShapeVector = Eigen::Matrix<double, kNumShapeDims, 1>;
// "thumb.metacarpal_mm", ..., "cmc.ring.z_mm", "mcp.little.y_mm", "thumb_base_yaw_deg", ...
const std::array<std::string, kNumShapeDims>& ShapeDimNames();
ShapeVector ShapeToVector(const HandShape& shape);
// The inverse of ShapeToVector (the frame's zeros restored). Not checked: call Check().
HandShape ShapeFromVector(const ShapeVector& v);

}  // namespace handfit
