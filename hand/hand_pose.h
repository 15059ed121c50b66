#pragma once
// Hand poses: the full 27-DOF vector (hand/joints.h gives the order) and the reduced
// parameterisation that applies the paper's constraints (hand/hand_model.h, HandConstraints).
//
// Reduced parameters (20), in this order:
//   0-5   wrist tx, ty, tz, phi_x, phi_y, phi_z
//   6-8   thumb cmc_rot (theta0), mcp_flex, ip
//   9-11  index mcp_abd, mcp_flex, pip
//   12-13 middle mcp_flex, pip
//   14-16 ring mcp_abd, mcp_flex, pip
//   17-19 little mcp_abd, mcp_flex, pip
// Mapping to the full 27 (ToFull): dip = 2/3 pip (II-V); middle mcp_abd = 0;
// thumb cmc_flex = m * cmc_rot + b (Eq. 18); thumb mcp_abd = cmc_rot / 7.5.

#include <array>
#include <string>

#include <Eigen/Geometry>

#include "core/rng.h"
#include "hand/hand_model.h"
#include "hand/joints.h"

namespace handfit {

struct HandPose {
  std::array<double, kNumDofs> q{};  // mm for wrist translation, rad otherwise

  double& operator[](int dof) { return q[dof]; }
  double operator[](int dof) const { return q[dof]; }
  // world_from_wrist = Trans(tx, ty, tz) * Rx(phi_x) * Ry(phi_y) * Rz(phi_z), Eq. (11).
  Eigen::Isometry3d WorldFromWrist() const;
  void SetWorldFromWrist(const Eigen::Isometry3d& world_from_wrist);
  bool AllFinite() const;
};

// The pose of the mirror image (hand/handedness.h): world_from_wrist (R, t) becomes (M R M, M t), the
// finger angles stay. A left hand at `pose` is the right hand at MirrorWristPose(pose) in the
// mirrored world, and back: the function is its own inverse.
HandPose MirrorWristPose(const HandPose& pose);

// Euler angles (phi_x, phi_y, phi_z) of R = Rx Ry Rz, with phi_y in [-pi/2, pi/2].
Eigen::Vector3d EulerXyzFromRotation(const Eigen::Matrix3d& r);
Eigen::Matrix3d RotationFromEulerXyz(const Eigen::Vector3d& phi);

inline constexpr int kNumReduced = 20;
enum ReducedIndex : int {
  kRWristTx = 0, kRWristTy, kRWristTz, kRWristRx, kRWristRy, kRWristRz,
  kRThumbCmcRot, kRThumbMcpFlex, kRThumbIp,
  kRIndexMcpAbd, kRIndexMcpFlex, kRIndexPip,
  kRMiddleMcpFlex, kRMiddlePip,
  kRRingMcpAbd, kRRingMcpFlex, kRRingPip,
  kRLittleMcpAbd, kRLittleMcpFlex, kRLittlePip
};

struct ReducedPose {
  std::array<double, kNumReduced> p{};
  double& operator[](int i) { return p[i]; }
  double operator[](int i) const { return p[i]; }
};

// One finger's reduced parameters: (MP abduction, MP flexion, PIP) for II-V, where the middle
// finger has no abduction (abd = -1, constraint 3), and (CMC rotation theta0, MP flexion, IP) for
// the thumb.
struct FingerReducedParams {
  int abd, flex, pip;
  // The same in that order without a missing abduction, padded with -1: {flex, pip, -1} (middle).
  constexpr std::array<int, 3> Present() const {
    return abd < 0 ? std::array<int, 3>{flex, pip, -1} : std::array<int, 3>{abd, flex, pip};
  }
};
constexpr FingerReducedParams ReducedParamsOf(Finger f) {
  switch (f) {
    case Finger::kThumb: return {kRThumbCmcRot, kRThumbMcpFlex, kRThumbIp};
    case Finger::kIndex: return {kRIndexMcpAbd, kRIndexMcpFlex, kRIndexPip};
    case Finger::kMiddle: return {-1, kRMiddleMcpFlex, kRMiddlePip};
    case Finger::kRing: return {kRRingMcpAbd, kRRingMcpFlex, kRRingPip};
    case Finger::kLittle: return {kRLittleMcpAbd, kRLittleMcpFlex, kRLittlePip};
  }
  return {-1, -1, -1};
}

// The full DOF that each reduced parameter sets (identity part of the mapping).
const std::array<int, kNumReduced>& ReducedToDof();
// Full DOF fixed by a constraint (not in the reduced set).
bool IsDependentDof(int dof);

// Applies the constraints. Exact (no tolerance involved).
HandPose ToFull(const HandModel& model, const ReducedPose& reduced);
// Drops the dependent DOF. Throws std::invalid_argument naming the joint when `pose` violates a
// constraint by more than `tolerance_rad`.
ReducedPose ToReduced(const HandModel& model, const HandPose& pose, double tolerance_rad = 1e-9);
// Largest constraint violation of `pose`, rad.
double ConstraintViolationRad(const HandModel& model, const HandPose& pose);

// Throws std::invalid_argument ("index_pip angle 95.0 deg outside [0.0, 90.0] deg") for the first
// DOF outside its limit (tolerance `slack_rad`), or for a non-finite value.
void CheckWithinLimits(const HandModel& model, const HandPose& pose, double slack_rad = 1e-9);
bool IsWithinLimits(const HandModel& model, const HandPose& pose, double slack_rad = 1e-9);

// Reduced lower/upper bounds implied by the model's limits (dependent DOF limits included:
// thumb cmc_rot is narrowed so that cmc_flex and mcp_abd stay within theirs).
std::array<JointLimit, kNumReduced> ReducedLimits(const HandModel& model);

// A constrained pose with every finger parameter uniform within ReducedLimits, the wrist at
// the origin with identity rotation. Seeded; same rng state, same pose on every platform.
HandPose SampleFingerPose(const HandModel& model, Rng& rng);

}  // namespace handfit
