#pragma once
// The marker residuals of subject calibration (fitter/calibration.cc) with their Jacobians written
// out: one marker of one frame, (site(shape, pose) - measured) / sigma, a function of the frame's
// 20 parameters and of one block of calibrated shape dimensions; and the frames' joint-limit
// penalty (JointLimitCost).
//
// A frame's parameters are its wrist rotation as an angle-axis increment omega about the frame's
// initial rotation (world_from_wrist = rotation0 R(omega), rad), its wrist translation t (mm) and
// the 14 reduced finger angles (hand/hand_pose.h order from kRThumbCmcRot, rad). A site p_in_wrist
// maps to the world as rotation0 R(omega) p_in_wrist + t. The fingertip sites come from the
// templated chains of fitter/shape_kinematics.h, differentiated by forward-mode Jets over the few
// values a tip depends on (the finger's shape block and its two or three angles), not over all the
// frame's and block's parameters at once: the frame's rotation and translation enter through the
// closed-form chain rule above. tests/fitter/calibration_costs_test.cc checks every Jacobian
// against autodiff of the whole chain.

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Core>
#include <ceres/jet.h>
#include <ceres/rotation.h>
#include <ceres/sized_cost_function.h>

#include "core/marker_set.h"
#include "core/units.h"
#include "fitter/shape_kinematics.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"

namespace handfit::calibration_internal {

constexpr int kFrameBlockSize = kNumReduced;
// Shape blocks: thumb (phalanges, CMC xyz, yaw in deg), index (phalanges, CMC xyz, MP x z), middle
// (phalanges, CMC xyz, MP x), ring and little (phalanges, CMC xyz, MP xyz), palm (site a's y z,
// site b's xyz).
constexpr int kThumbBlockSize = 7, kIndexBlockSize = 8, kMiddleBlockSize = 7, kOuterBlockSize = 9, kPalmBlockSize = 5;

constexpr int ShapeBlockSize(Finger f) {
  switch (f) {
    case Finger::kThumb: return kThumbBlockSize;
    case Finger::kIndex: return kIndexBlockSize;
    case Finger::kMiddle: return kMiddleBlockSize;
    default: return kOuterBlockSize;
  }
}

// world_from_wrist of one frame, rotation0 R(omega) and t, with the derivative of a mapped point
// with respect to omega.
class FrameTransform {
 public:
  FrameTransform(const double* frame, const Eigen::Matrix3d& rotation0) : frame_(frame), rotation0_(rotation0) {
    double r[9];
    ceres::AngleAxisToRotationMatrix(frame, ceres::ColumnMajorAdapter3x3(r));
    world_from_wrist_rotation_ = rotation0 * Eigen::Map<const Eigen::Matrix3d>(r);
  }
  const Eigen::Matrix3d& rotation() const { return world_from_wrist_rotation_; }
  Eigen::Vector3d Apply(const Eigen::Vector3d& p_in_wrist) const {
    return world_from_wrist_rotation_ * p_in_wrist + Eigen::Vector3d(frame_[3], frame_[4], frame_[5]);
  }
  // d Apply(p) / d omega, 3x3: R(omega) p differentiated by Jets over omega alone.
  Eigen::Matrix3d DApplyDOmega(const Eigen::Vector3d& p_in_wrist) const {
    using J3 = ceres::Jet<double, 3>;
    const J3 omega[3] = {J3(frame_[0], 0), J3(frame_[1], 1), J3(frame_[2], 2)};
    const J3 p[3] = {J3(p_in_wrist.x()), J3(p_in_wrist.y()), J3(p_in_wrist.z())};
    J3 rotated[3];
    ceres::AngleAxisRotatePoint(omega, p, rotated);
    Eigen::Matrix3d d;
    for (int r = 0; r < 3; ++r) d.row(r) = rotated[r].v.transpose();
    return rotation0_ * d;
  }

 private:
  const double* frame_;
  const Eigen::Matrix3d& rotation0_;
  Eigen::Matrix3d world_from_wrist_rotation_;
};

using RowMajor3xN = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>;

// Residual and frame Jacobian of a site at p_in_wrist; the block Jacobian is the caller's.
inline void FrameResidual(const FrameTransform& transform, const Eigen::Vector3d& p_in_wrist,
                          const Eigen::Vector3d& measured, double inv_sigma, double* residual, double* frame_jacobian) {
  Eigen::Map<Eigen::Vector3d> r(residual);
  r = (transform.Apply(p_in_wrist) - measured) * inv_sigma;
  if (frame_jacobian == nullptr) return;
  Eigen::Map<Eigen::Matrix<double, 3, kFrameBlockSize, Eigen::RowMajor>> j(frame_jacobian);
  j.setZero();
  j.leftCols<3>() = transform.DApplyDOmega(p_in_wrist) * inv_sigma;
  j.middleCols<3>(3) = Eigen::Matrix3d::Identity() * inv_sigma;
}

// Marker a (wrist) or b (palm), fixed in W: a = (0, palm[0], palm[1]) (a.x = 0 defines W's origin
// along x), b = (palm[2], palm[3], palm[4]).
class PalmSiteCost final : public ceres::SizedCostFunction<3, kFrameBlockSize, kPalmBlockSize> {
 public:
  PalmSiteCost(bool wrist_marker, const Eigen::Matrix3d& rotation0, const Eigen::Vector3d& measured, double inv_sigma)
      : wrist_marker_(wrist_marker), rotation0_(rotation0), measured_(measured), inv_sigma_(inv_sigma) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* palm = parameters[1];
    const Eigen::Vector3d p =
        wrist_marker_ ? Eigen::Vector3d(0, palm[0], palm[1]) : Eigen::Vector3d(palm[2], palm[3], palm[4]);
    const FrameTransform transform(parameters[0], rotation0_);
    FrameResidual(transform, p, measured_, inv_sigma_, residuals, jacobians ? jacobians[0] : nullptr);
    if (jacobians == nullptr || jacobians[1] == nullptr) return true;
    Eigen::Map<Eigen::Matrix<double, 3, kPalmBlockSize, Eigen::RowMajor>> j(jacobians[1]);
    j.setZero();
    const Eigen::Matrix3d r = transform.rotation() * inv_sigma_;
    if (wrist_marker_) {
      j.leftCols<2>() = r.rightCols<2>();
    } else {
      j.rightCols<3>() = r;
    }
    return true;
  }

 private:
  bool wrist_marker_;
  Eigen::Matrix3d rotation0_;
  Eigen::Vector3d measured_;
  double inv_sigma_;
};

// The tip marker site of finger F in W from its shape block (ShapeBlockSize(F) values) and its
// TipAngles(F) reduced angles in FingerReducedParams::Present() order; T is double or a Jet.
constexpr int TipAngles(Finger f) { return f == Finger::kMiddle ? 2 : 3; }

template <Finger F, typename T>
Vec3<T> TipSiteInWrist(const T* block, const T* angles, double tip_offset_mm, const HandConstraints& constraints) {
  const Vec3<T> cmc(block[3], block[4], block[5]);
  if constexpr (F == Finger::kThumb) {
    return ThumbTipMarkerInWrist(block, cmc, block[6] * T(kPi / 180.0), angles[0], angles[1], angles[2], tip_offset_mm,
                                 constraints);
  } else if constexpr (F == Finger::kMiddle) {
    return FingerTipMarkerInWrist(block, cmc, Vec3<T>(block[6], T(0), T(0)), T(0), angles[0], angles[1], tip_offset_mm,
                                  constraints);
  } else if constexpr (F == Finger::kIndex) {
    return FingerTipMarkerInWrist(block, cmc, Vec3<T>(block[6], T(0), block[7]), angles[0], angles[1], angles[2],
                                  tip_offset_mm, constraints);
  } else {
    return FingerTipMarkerInWrist(block, cmc, Vec3<T>(block[6], block[7], block[8]), angles[0], angles[1], angles[2],
                                  tip_offset_mm, constraints);
  }
}

// The tip marker of finger F in one frame.
template <Finger F>
class TipMarkerCost final : public ceres::SizedCostFunction<3, kFrameBlockSize, ShapeBlockSize(F)> {
 public:
  static constexpr int kBlock = ShapeBlockSize(F), kAngles = TipAngles(F);

  TipMarkerCost(const Eigen::Matrix3d& rotation0, const Eigen::Vector3d& measured, double inv_sigma,
                double tip_offset_mm, const HandConstraints& constraints)
      : rotation0_(rotation0), measured_(measured), inv_sigma_(inv_sigma), tip_offset_mm_(tip_offset_mm),
        constraints_(constraints) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* frame = parameters[0];
    const double* block = parameters[1];
    constexpr std::array<int, 3> kAngleIndex = ReducedParamsOf(F).Present();
    const FrameTransform transform(frame, rotation0_);
    if (jacobians == nullptr) {
      double angles[kAngles];
      for (int a = 0; a < kAngles; ++a) angles[a] = frame[kAngleIndex[a]];
      const Vec3<double> tip = TipSiteInWrist<F, double>(block, angles, tip_offset_mm_, constraints_);
      FrameResidual(transform, tip, measured_, inv_sigma_, residuals, nullptr);
      return true;
    }
    using Jet = ceres::Jet<double, kBlock + kAngles>;
    Jet block_jets[kBlock], angle_jets[kAngles];
    for (int i = 0; i < kBlock; ++i) block_jets[i] = Jet(block[i], i);
    for (int a = 0; a < kAngles; ++a) angle_jets[a] = Jet(frame[kAngleIndex[a]], kBlock + a);
    const Vec3<Jet> tip = TipSiteInWrist<F, Jet>(block_jets, angle_jets, tip_offset_mm_, constraints_);
    const Eigen::Vector3d tip_in_wrist(tip.x().a, tip.y().a, tip.z().a);
    Eigen::Matrix<double, 3, kBlock + kAngles> d_tip;
    for (int r = 0; r < 3; ++r) d_tip.row(r) = tip[r].v.transpose();
    FrameResidual(transform, tip_in_wrist, measured_, inv_sigma_, residuals, jacobians[0]);
    const Eigen::Matrix3d r = transform.rotation() * inv_sigma_;
    if (jacobians[0] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 3, kFrameBlockSize, Eigen::RowMajor>> j(jacobians[0]);
      for (int a = 0; a < kAngles; ++a) j.col(kAngleIndex[a]) = r * d_tip.col(kBlock + a);
    }
    if (jacobians[1] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 3, kBlock, Eigen::RowMajor>> j(jacobians[1]);
      j = r * d_tip.template leftCols<kBlock>();
    }
    return true;
  }

 private:
  Eigen::Matrix3d rotation0_;
  Eigen::Vector3d measured_;
  double inv_sigma_;
  double tip_offset_mm_;
  HandConstraints constraints_;
};

// The joint limits of one frame's finger parameters as a stiff penalty of scale e (rad): zero
// within the limits, (q - limit) / e beyond them, the corner between rounded over `rounding` (rad)
// either side of the limit: with d = q - clamp(q, lo + rounding, hi - rounding), the residual is
// sign(d) (sqrt(d^2 + rounding^2) - rounding) / e, whose slope is continuous. Hard bounds in the
// solver (projected steps) stall on this problem, whose information about the shape comes largely
// from frames at the limits (a straight finger, a fist). With a sharp corner the Gauss-Newton model
// of a frame just inside a limit has no penalty: the steps cross the limit and come back, and the
// solver circles the minimum for hundreds of iterations. A hinge that is not zero well inside the
// limit would bias those frames; this one is nonzero only within `rounding` of it (docs/hands.md,
// "Solver").
class JointLimitCost final : public ceres::SizedCostFunction<kNumReduced - kRThumbCmcRot, kFrameBlockSize> {
 public:
  JointLimitCost(const std::array<JointLimit, kNumReduced>& limits, double scale_rad, double rounding_rad)
      : limits_(limits), stiffness_(1.0 / scale_rad), rounding_(rounding_rad) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* x = parameters[0];
    constexpr int kN = kNumReduced - kRThumbCmcRot;
    double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
    if (jac != nullptr) std::fill(jac, jac + kN * kFrameBlockSize, 0.0);
    for (int i = 0; i < kN; ++i) {
      const int r = kRThumbCmcRot + i;
      const double rounding = std::min(rounding_, 0.25 * (limits_[r].upper - limits_[r].lower));
      const double d = x[r] - std::clamp(x[r], limits_[r].lower + rounding, limits_[r].upper - rounding);
      if (d == 0.0) {
        residuals[i] = 0.0;
        continue;
      }
      const double h = std::hypot(d, rounding);
      residuals[i] = stiffness_ * std::copysign(h - rounding, d);
      if (jac != nullptr) jac[i * kFrameBlockSize + r] = stiffness_ * std::abs(d) / h;
    }
    return true;
  }

 private:
  std::array<JointLimit, kNumReduced> limits_;
  double stiffness_;
  double rounding_;
};

// The cost of finger f's tip marker in one frame (owned by the caller, or by a ceres::Problem).
inline ceres::CostFunction* NewTipMarkerCost(Finger f, const Eigen::Matrix3d& rotation0,
                                             const Eigen::Vector3d& measured, double inv_sigma, double tip_offset_mm,
                                             const HandConstraints& constraints) {
  switch (f) {
    case Finger::kThumb:
      return new TipMarkerCost<Finger::kThumb>(rotation0, measured, inv_sigma, tip_offset_mm, constraints);
    case Finger::kIndex:
      return new TipMarkerCost<Finger::kIndex>(rotation0, measured, inv_sigma, tip_offset_mm, constraints);
    case Finger::kMiddle:
      return new TipMarkerCost<Finger::kMiddle>(rotation0, measured, inv_sigma, tip_offset_mm, constraints);
    case Finger::kRing:
      return new TipMarkerCost<Finger::kRing>(rotation0, measured, inv_sigma, tip_offset_mm, constraints);
    case Finger::kLittle: break;
  }
  return new TipMarkerCost<Finger::kLittle>(rotation0, measured, inv_sigma, tip_offset_mm, constraints);
}

}  // namespace handfit::calibration_internal
