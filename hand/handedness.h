#pragma once
// Left and right hands. The model is built as a right hand; a left hand is its mirror image
// through the wrist frame's x-y plane, M = diag(1, 1, -1) (docs/conventions.md, "Left hands"): the
// same shape, the same 27 angles, the same limits, and every point of the hand mirrored, so a left
// hand's thumb is at -z (x distal, y volar, z = x cross y ulnar).
//
// Everything that mirrors uses the functions below. With the input frame mirrored by the same M
// (MirrorPoint on world points), a left hand posed at (R, t) in the world is a right hand posed at
// (M R M, M t) in the mirrored world, with the same finger angles (MirrorWristPose): R = Rx Ry Rz of
// (phi_x, phi_y, phi_z) becomes that of (-phi_x, -phi_y, phi_z), t = (tx, ty, -tz). That is how the
// fitter fits a left hand: mirror the markers, fit the right hand, mirror the result (exact).

#include <string>

#include <Eigen/Geometry>

#include "core/marker_set.h"

namespace handfit {

enum class Side { kRight, kLeft };

// "right", "left". SideFromName throws std::invalid_argument naming the value and the choices.
std::string SideName(Side side);
Side SideFromName(const std::string& name);

// M p: z negated.
inline Eigen::Vector3d MirrorPoint(const Eigen::Vector3d& p) { return {p.x(), p.y(), -p.z()}; }

// M T M: the mirror image of a rigid transform (still proper: det = +1).
Eigen::Isometry3d MirrorConjugate(const Eigen::Isometry3d& transform);

// Every point (and ray) mirrored by M in the markers' frame.
MarkerSet MirrorMarkers(const MarkerSet& markers);
MarkerObservations MirrorObservations(const MarkerObservations& observations);

}  // namespace handfit
