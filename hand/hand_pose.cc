#include "hand/hand_pose.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/units.h"

namespace handfit {

Eigen::Matrix3d RotationFromEulerXyz(const Eigen::Vector3d& phi) {
  return (Eigen::AngleAxisd(phi.x(), Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(phi.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(phi.z(), Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

Eigen::Vector3d EulerXyzFromRotation(const Eigen::Matrix3d& r) {
  // R = Rx Ry Rz: r(0,2) = sin(phi_y); r(1,2) = -sin(phi_x) cos(phi_y); r(2,2) = cos(phi_x) cos(phi_y);
  // r(0,1) = -cos(phi_y) sin(phi_z); r(0,0) = cos(phi_y) cos(phi_z).
  // atan2 rather than asin: asin loses half the digits near phi_y = +-pi/2.
  const double cy = std::hypot(r(0, 0), r(0, 1));
  const double phi_y = std::atan2(r(0, 2), cy);
  if (cy > 1e-12) {
    return {std::atan2(-r(1, 2), r(2, 2)), phi_y, std::atan2(-r(0, 1), r(0, 0))};
  }
  // Gimbal lock: only phi_x + sign * phi_z is defined; put it all in phi_x.
  return {std::atan2(r(2, 1), r(1, 1)), phi_y, 0.0};
}

Eigen::Isometry3d HandPose::WorldFromWrist() const {
  Eigen::Isometry3d world_from_wrist = Eigen::Isometry3d::Identity();
  world_from_wrist.linear() = RotationFromEulerXyz({q[kWristRx], q[kWristRy], q[kWristRz]});
  world_from_wrist.translation() = Eigen::Vector3d(q[kWristTx], q[kWristTy], q[kWristTz]);
  return world_from_wrist;
}

void HandPose::SetWorldFromWrist(const Eigen::Isometry3d& world_from_wrist) {
  const Eigen::Vector3d phi = EulerXyzFromRotation(world_from_wrist.linear());
  const Eigen::Vector3d t = world_from_wrist.translation();
  q[kWristTx] = t.x();
  q[kWristTy] = t.y();
  q[kWristTz] = t.z();
  q[kWristRx] = phi.x();
  q[kWristRy] = phi.y();
  q[kWristRz] = phi.z();
}

bool HandPose::AllFinite() const {
  return std::all_of(q.begin(), q.end(), [](double v) { return std::isfinite(v); });
}

const std::array<int, kNumReduced>& ReducedToDof() {
  static const std::array<int, kNumReduced> kMap = {
      kWristTx,      kWristTy,       kWristTz,  kWristRx,       kWristRy,       kWristRz,   kThumbCmcRot,
      kThumbMcpFlex, kThumbIp,       kIndexMcpAbd, kIndexMcpFlex, kIndexPip,   kMiddleMcpFlex, kMiddlePip,
      kRingMcpAbd,   kRingMcpFlex,   kRingPip,  kLittleMcpAbd,  kLittleMcpFlex, kLittlePip};
  return kMap;
}

bool IsDependentDof(int dof) {
  return dof == kThumbCmcFlex || dof == kThumbMcpAbd || dof == kMiddleMcpAbd || dof == kIndexDip ||
         dof == kMiddleDip || dof == kRingDip || dof == kLittleDip;
}

namespace {

// The value each dependent DOF must take given the independent ones.
double DependentValue(const HandConstraints& c, const HandPose& pose, int dof) {
  switch (dof) {
    case kThumbCmcFlex: return c.thumb_cmc_slope * pose[kThumbCmcRot] + c.thumb_cmc_intercept_rad;
    case kThumbMcpAbd: return c.thumb_mcp_abd_from_cmc_rot * pose[kThumbCmcRot];
    case kMiddleMcpAbd: return 0.0;
    default: return c.dip_from_pip * pose[dof - 1];  // the DIP of II-V, from its PIP
  }
}

constexpr std::array<int, 7> kDependentDofs = {kThumbCmcFlex, kThumbMcpAbd, kMiddleMcpAbd, kIndexDip,
                                               kMiddleDip,    kRingDip,     kLittleDip};

}  // namespace

HandPose ToFull(const HandModel& model, const ReducedPose& reduced) {
  HandPose pose;
  const auto& map = ReducedToDof();
  for (int i = 0; i < kNumReduced; ++i) pose[map[i]] = reduced[i];
  for (int dof : kDependentDofs) pose[dof] = DependentValue(model.constraints(), pose, dof);
  return pose;
}

double ConstraintViolationRad(const HandModel& model, const HandPose& pose) {
  double worst = 0.0;
  for (int dof : kDependentDofs) {
    worst = std::max(worst, std::abs(pose[dof] - DependentValue(model.constraints(), pose, dof)));
  }
  return worst;
}

ReducedPose ToReduced(const HandModel& model, const HandPose& pose, double tolerance_rad) {
  for (int dof : kDependentDofs) {
    const double expected = DependentValue(model.constraints(), pose, dof);
    HANDFIT_CHECK(std::abs(pose[dof] - expected) <= tolerance_rad,
                  DofNames()[dof] << " = " << RadToDeg(pose[dof]) << " deg violates its constraint (expected "
                                  << RadToDeg(expected) << " deg)");
  }
  ReducedPose reduced;
  const auto& map = ReducedToDof();
  for (int i = 0; i < kNumReduced; ++i) reduced[i] = pose[map[i]];
  return reduced;
}

void CheckWithinLimits(const HandModel& model, const HandPose& pose, double slack_rad) {
  for (int dof = 0; dof < kNumDofs; ++dof) {
    const double v = pose[dof];
    const std::string& name = DofNames()[dof];
    HANDFIT_CHECK(std::isfinite(v), name << " is not finite (" << v << ")");
    const JointLimit& lim = model.limit(dof);
    if (IsTranslationDof(dof)) continue;
    HANDFIT_CHECK(v >= lim.lower - slack_rad && v <= lim.upper + slack_rad,
                  name << " angle " << RadToDeg(v) << " deg outside [" << RadToDeg(lim.lower) << ", "
                       << RadToDeg(lim.upper) << "] deg");
  }
}

bool IsWithinLimits(const HandModel& model, const HandPose& pose, double slack_rad) {
  try {
    CheckWithinLimits(model, pose, slack_rad);
    return true;
  } catch (const std::invalid_argument&) {
    return false;
  }
}

std::array<JointLimit, kNumReduced> ReducedLimits(const HandModel& model) {
  std::array<JointLimit, kNumReduced> limits{};
  const auto& map = ReducedToDof();
  for (int i = 0; i < kNumReduced; ++i) limits[i] = model.limit(map[i]);
  // Narrow theta0 so that the coupled theta1 = m theta0 + b and mcp_abd = theta0 / 7.5 stay legal.
  const HandConstraints& c = model.constraints();
  JointLimit& rot = limits[kRThumbCmcRot];
  auto narrow = [&rot](double k, double b, const JointLimit& dep) {
    double lo = (dep.lower - b) / k, hi = (dep.upper - b) / k;
    if (k < 0) std::swap(lo, hi);
    rot.lower = std::max(rot.lower, lo);
    rot.upper = std::min(rot.upper, hi);
  };
  narrow(c.thumb_cmc_slope, c.thumb_cmc_intercept_rad, model.limit(kThumbCmcFlex));
  narrow(c.thumb_mcp_abd_from_cmc_rot, 0.0, model.limit(kThumbMcpAbd));
  return limits;
}

HandPose MirrorWristPose(const HandPose& pose) {
  // M Rx(a) Ry(b) Rz(c) M = Rx(-a) Ry(-b) Rz(c): exact sign flips, no trigonometry.
  HandPose out = pose;
  out[kWristTz] = -pose[kWristTz];
  out[kWristRx] = -pose[kWristRx];
  out[kWristRy] = -pose[kWristRy];
  return out;
}

HandPose SampleFingerPose(const HandModel& model, Rng& rng) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  ReducedPose reduced;
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) reduced[i] = UniformReal(rng, limits[i].lower, limits[i].upper);
  return ToFull(model, reduced);
}

}  // namespace handfit
