#pragma once
// Names and indices of the hand's degrees of freedom, frames, keypoints.
//
// Pose vector (27 DOF, paper §2.1), in this order:
//   0-2   wrist translation tx, ty, tz (mm, wrist origin in the world frame)
//   3-5   wrist rotation phi_x, phi_y, phi_z (rad): R = Rx(phi_x) Ry(phi_y) Rz(phi_z), Eq. (11)
//   6-10  thumb: cmc_rot (theta0), cmc_flex (theta1), mcp_abd, mcp_flex (theta2), ip (theta3)
//   11-14 index: mcp_abd, mcp_flex (theta2), pip (theta3), dip (theta4)
//   15-18 middle, 19-22 ring, 23-26 little: same as index.
// Positive flexion bends towards the palm; positive abduction of fingers II-V turns towards the
// thumb (radial). docs/conventions.md has the frames and the sign conventions.

#include <array>
#include <string>

namespace handfit {

enum class Finger : int { kThumb = 0, kIndex, kMiddle, kRing, kLittle };
inline constexpr int kNumFingers = 5;
inline constexpr std::array<Finger, kNumFingers> kAllFingers = {Finger::kThumb, Finger::kIndex, Finger::kMiddle,
                                                                Finger::kRing, Finger::kLittle};

enum Dof : int {
  kWristTx = 0, kWristTy, kWristTz, kWristRx, kWristRy, kWristRz,
  kThumbCmcRot, kThumbCmcFlex, kThumbMcpAbd, kThumbMcpFlex, kThumbIp,
  kIndexMcpAbd, kIndexMcpFlex, kIndexPip, kIndexDip,
  kMiddleMcpAbd, kMiddleMcpFlex, kMiddlePip, kMiddleDip,
  kRingMcpAbd, kRingMcpFlex, kRingPip, kRingDip,
  kLittleMcpAbd, kLittleMcpFlex, kLittlePip, kLittleDip,
  kNumDofs
};
static_assert(kNumDofs == 27, "the paper's hand has 27 DOF");

// First finger DOF of each finger (thumb 6, index 11, middle 15, ring 19, little 23).
constexpr int FirstDof(Finger f) { return f == Finger::kThumb ? kThumbCmcRot : kIndexMcpAbd + 4 * (static_cast<int>(f) - 1); }
constexpr int FingerIndex(Finger f) { return static_cast<int>(f); }

// "index", "thumb", ...
const std::string& FingerName(Finger f);
// "wrist_tx", ..., "thumb_cmc_rot", ..., "little_dip"; index by Dof.
const std::array<std::string, kNumDofs>& DofNames();
// Dof index for a name, or -1.
int DofFromName(const std::string& name);
// True for the three translation DOF (mm); all others are angles (rad).
constexpr bool IsTranslationDof(int dof) { return dof >= kWristTx && dof <= kWristTz; }

// The 21 standard hand keypoints (the common OpenPose/MANO order): wrist; thumb CMC, MCP, IP,
// tip; then for index, middle, ring, little: MCP, PIP, DIP, tip.
inline constexpr int kNumKeypoints = 21;
const std::array<std::string, kNumKeypoints>& KeypointNames();
constexpr int TipKeypoint(Finger f) { return 4 + 4 * static_cast<int>(f); }

// Kinematic frames: frame 0 is the wrist; each finger has a base frame (its joint 1, the
// carpometacarpal point inside the palm) followed by one frame per D-H row, the last being the
// fingertip. Frames are in topological order (parent < child).
inline constexpr int kRowsPerFinger = 5;
inline constexpr int kFramesPerFinger = kRowsPerFinger + 1;
inline constexpr int kNumFrames = 1 + kNumFingers * kFramesPerFinger;
// Frame k (0 = base, 5 = tip) of finger f.
constexpr int FrameIndex(Finger f, int k) { return 1 + static_cast<int>(f) * kFramesPerFinger + k; }
// The frame in which the finger's flexion chain is planar, after MP abduction and before MP
// flexion: the "MP frame" of Eq. (15)-(17). Finger row k ends at frame k + 1: for fingers II-V
// rows are (metacarpal, mcp_abd, mcp_flex, pip, dip), so the MP frame is 2; for the thumb rows
// are (cmc_rot, cmc_flex, mcp_abd, mcp_flex, ip), so it is 3.
constexpr int MpFrame(Finger f) { return f == Finger::kThumb ? 3 : 2; }

}  // namespace handfit
