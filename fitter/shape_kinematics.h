#pragma once
// The marker sites of a right hand as functions of its shape (hand/hand_shape.h) and its reduced
// finger angles (hand/hand_pose.h), templated on the scalar so that Ceres can differentiate them
// with respect to both (fitter/calibration.cc). The same chains as HandModel + ForwardKinematics
// (hand/hand_model.h: D-H rows A = Rz(theta) Tz(d) Tx(a) Rx(alpha), the paper's constraints), written
// out for one fingertip at a time; tests/fitter/calibration_test.cc checks them against
// ForwardKinematics to 1e-9 mm. Wrist frame W, mm, angles rad.

#include <cmath>

#include <Eigen/Core>

#include "hand/hand_model.h"

namespace handfit {

template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;

namespace shape_kinematics_internal {

// Rz(theta) v.
template <typename T>
Vec3<T> RotZ(const T& theta, const Vec3<T>& v) {
  using std::cos;
  using std::sin;
  const T c = cos(theta), s = sin(theta);
  return Vec3<T>(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
}
// Rx(+90 deg) v and Rx(-90 deg) v.
template <typename T>
Vec3<T> RotXPlus90(const Vec3<T>& v) {
  return Vec3<T>(v.x(), -v.z(), v.y());
}
template <typename T>
Vec3<T> RotXMinus90(const Vec3<T>& v) {
  return Vec3<T>(v.x(), v.z(), -v.y());
}

// The tip of a planar chain of three links (x-y plane), angles cumulative.
template <typename T>
Vec3<T> PlanarTip(const T& l0, const T& l1, const T& l2, const T& q0, const T& q1, const T& q2) {
  using std::cos;
  using std::sin;
  const T a1 = q0, a2 = q0 + q1, a3 = q0 + q1 + q2;
  return Vec3<T>(l0 * cos(a1) + l1 * cos(a2) + l2 * cos(a3), l0 * sin(a1) + l1 * sin(a2) + l2 * sin(a3), T(0));
}

}  // namespace shape_kinematics_internal

// Tip marker site of finger II-V in W. `phalanx_mm`: proximal, middle, distal; `cmc`, `mcp`: the
// finger's carpometacarpal point and MP joint in W; `abd`, `flex`, `pip`: its reduced angles (the
// middle finger's abd is 0, constraint 3); the DIP is constraints.dip_from_pip * pip.
template <typename T>
Vec3<T> FingerTipMarkerInWrist(const T* phalanx_mm, const Vec3<T>& cmc, const Vec3<T>& mcp, const T& abd, const T& flex,
                               const T& pip, double tip_offset_mm, const HandConstraints& constraints) {
  using namespace shape_kinematics_internal;
  const Vec3<T> metacarpal = mcp - cmc;
  const T length = metacarpal.norm();
  const Vec3<T> x = metacarpal / length;
  const Vec3<T> volar(T(0), T(1), T(0));
  Vec3<T> y = volar - volar.dot(x) * x;
  y /= y.norm();
  const Vec3<T> z = x.cross(y);
  const Vec3<T> planar = PlanarTip(phalanx_mm[0], phalanx_mm[1], phalanx_mm[2] + T(tip_offset_mm), flex, pip,
                                   T(constraints.dip_from_pip) * pip);
  // Rows mcp_abd (alpha -90 deg) then the metacarpal (a = its length, alpha +90 deg).
  Vec3<T> p = RotZ(abd, RotXMinus90(planar));
  p = RotXPlus90(p);
  p.x() += length;
  return cmc + x * p.x() + y * p.y() + z * p.z();
}

// Tip marker site of the thumb in W. `phalanx_mm`: metacarpal, proximal, distal; `cmc`: its CMC
// point; `yaw_rad`: its base frame's yaw in W's palm plane; `cmc_rot`, `mcp_flex`, `ip`: its reduced
// angles (cmc_flex and mcp_abd follow from cmc_rot by the constraints).
template <typename T>
Vec3<T> ThumbTipMarkerInWrist(const T* phalanx_mm, const Vec3<T>& cmc, const T& yaw_rad, const T& cmc_rot,
                              const T& mcp_flex, const T& ip, double tip_offset_mm,
                              const HandConstraints& constraints) {
  using namespace shape_kinematics_internal;
  using std::cos;
  using std::sin;
  const T cmc_flex = T(constraints.thumb_cmc_slope) * cmc_rot + T(constraints.thumb_cmc_intercept_rad);
  const T mcp_abd = T(constraints.thumb_mcp_abd_from_cmc_rot) * cmc_rot;
  const Vec3<T> planar = PlanarTip(phalanx_mm[1], phalanx_mm[2] + T(tip_offset_mm), T(0), mcp_flex, ip, T(0));
  Vec3<T> p = RotZ(mcp_abd, RotXMinus90(planar));  // mcp_abd row (alpha -90 deg)
  p = RotXMinus90(p);                              // cmc_flex row: Rx(-90), then Tx(metacarpal), then Rz
  p.x() += phalanx_mm[0];
  p = RotZ(cmc_flex, p);
  p = RotZ(cmc_rot, RotXPlus90(p));  // cmc_rot row (alpha +90 deg)
  // Base frame: x at `yaw` in the palm plane, y volar, z = x cross y.
  const Vec3<T> x(cos(yaw_rad), T(0), sin(yaw_rad));
  const Vec3<T> z(-sin(yaw_rad), T(0), cos(yaw_rad));
  return cmc + x * p.x() + Vec3<T>(T(0), T(1), T(0)) * p.y() + z * p.z();
}

}  // namespace handfit
