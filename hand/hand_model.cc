#include "hand/hand_model.h"

#include <cmath>
#include <limits>

#include "core/check.h"
#include "core/units.h"

namespace handfit {
namespace {

constexpr double kHalfPi = kPi / 2;

// A frame at `origin` with x along `x_dir` and y as close to `y_hint` as orthogonality allows.
Eigen::Isometry3d FrameFromAxes(const Eigen::Vector3d& origin, const Eigen::Vector3d& x_dir,
                                const Eigen::Vector3d& y_hint) {
  const Eigen::Vector3d x = x_dir.normalized();
  const Eigen::Vector3d y = (y_hint - y_hint.dot(x) * x).normalized();
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
  frame.linear().col(0) = x;
  frame.linear().col(1) = y;
  frame.linear().col(2) = x.cross(y);
  frame.translation() = origin;
  return frame;
}

std::array<JointLimit, kNumDofs> DefaultLimits() {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::array<JointLimit, kNumDofs> limits{};
  for (int d = kWristTx; d <= kWristTz; ++d) limits[d] = {-kInf, kInf};
  limits[kWristRx] = {-kPi, kPi};
  limits[kWristRy] = {-kHalfPi, kHalfPi};
  limits[kWristRz] = {-kPi, kPi};
  limits[kThumbCmcRot] = {DegToRad(-15), DegToRad(60)};
  limits[kThumbCmcFlex] = {DegToRad(0), DegToRad(70)};
  limits[kThumbMcpAbd] = {DegToRad(-15), DegToRad(15)};
  limits[kThumbMcpFlex] = {DegToRad(0), DegToRad(45)};   // §4.2
  limits[kThumbIp] = {DegToRad(0), DegToRad(90)};        // §4.2
  for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle}) {
    const int d = FirstDof(f);
    limits[d] = {DegToRad(-20), DegToRad(20)};      // MP abduction
    limits[d + 1] = {DegToRad(0), DegToRad(90)};    // MP flexion, §4.2
    limits[d + 2] = {DegToRad(0), DegToRad(90)};    // PIP, §4.2
    limits[d + 3] = {DegToRad(0), DegToRad(60)};    // DIP = 2/3 PIP
  }
  return limits;
}

}  // namespace

void HandScale::Check() const {
  HANDFIT_CHECK(std::isfinite(uniform) && uniform >= 0.5 && uniform <= 2.0,
                "hand scale " << uniform << " outside [0.5, 2]");
  for (int f = 0; f < kNumFingers; ++f) {
    HANDFIT_CHECK(std::isfinite(finger[f]) && finger[f] >= 0.5 && finger[f] <= 2.0,
                  FingerName(static_cast<Finger>(f)) << " finger scale " << finger[f] << " outside [0.5, 2]");
  }
}

Eigen::Isometry3d DhTransform(const DhRow& row, double theta_rad) {
  const double ct = std::cos(theta_rad), st = std::sin(theta_rad);
  const double ca = std::cos(row.alpha_rad), sa = std::sin(row.alpha_rad);
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity();
  a.matrix() << ct, -st * ca, st * sa, row.a_mm * ct,  //
      st, ct * ca, -ct * sa, row.a_mm * st,            //
      0, sa, ca, row.d_mm,                             //
      0, 0, 0, 1;
  return a;
}

HandModel::HandModel(const HandScale& scale) : HandModel(HandShape::Default(), scale, Side::kRight) {}

HandModel::HandModel(const HandShape& shape, const HandScale& scale, Side side)
    : shape_(shape), scale_(scale), side_(side), limits_(DefaultLimits()) {
  shape_.Check();
  scale_.Check();
  const double s = scale_.uniform;
  const Eigen::Vector3d volar = Eigen::Vector3d::UnitY();
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    const double finger_s = s * scale_.finger[i];
    const std::array<double, 3>& phalanx = shape_.phalanx_mm[i];
    const int d = FirstDof(f);
    std::array<DhRow, kRowsPerFinger>& rows = rows_[i];
    if (f == Finger::kThumb) {
      const double yaw = DegToRad(shape_.thumb_base_yaw_deg);
      wrist_from_base_[i] =
          FrameFromAxes(s * shape_.cmc_in_wrist[i], Eigen::Vector3d(std::cos(yaw), 0, std::sin(yaw)), volar);
      rows[0] = {0.0, kHalfPi, 0.0, 0.0, kThumbCmcRot};
      rows[1] = {s * phalanx[0], -kHalfPi, 0.0, 0.0, kThumbCmcFlex};
      rows[2] = {0.0, -kHalfPi, 0.0, 0.0, kThumbMcpAbd};
      rows[3] = {phalanx[1] * finger_s, 0.0, 0.0, 0.0, kThumbMcpFlex};
      rows[4] = {phalanx[2] * finger_s, 0.0, 0.0, 0.0, kThumbIp};
    } else {
      const Eigen::Vector3d cmc = s * shape_.cmc_in_wrist[i];
      const Eigen::Vector3d mcp = s * shape_.mcp_in_wrist[i];
      wrist_from_base_[i] = FrameFromAxes(cmc, mcp - cmc, volar);
      rows[0] = {(mcp - cmc).norm(), kHalfPi, 0.0, 0.0, -1};
      rows[1] = {0.0, -kHalfPi, 0.0, 0.0, d};
      rows[2] = {phalanx[0] * finger_s, 0.0, 0.0, 0.0, d + 1};
      rows[3] = {phalanx[1] * finger_s, 0.0, 0.0, 0.0, d + 2};
      rows[4] = {phalanx[2] * finger_s, 0.0, 0.0, 0.0, d + 3};
    }
  }
  parent_[0] = -1;
  for (Finger f : kAllFingers) {
    parent_[FrameIndex(f, 0)] = 0;
    for (int k = 1; k < kFramesPerFinger; ++k) parent_[FrameIndex(f, k)] = FrameIndex(f, k - 1);
  }
  wrist_marker_in_wrist_ = s * shape_.wrist_marker_in_wrist;
  palm_marker_in_wrist_ = s * shape_.palm_marker_in_wrist;
  tip_marker_offset_mm_ = s * shape_.tip_marker_offset_mm;
  if (side_ == Side::kLeft) MirrorToLeft();
}

void HandModel::MirrorToLeft() {
  // M A M for every fixed transform and D-H row (M = diag(1, 1, -1), hand/handedness.h):
  // M Rz(theta) Tz(d) Tx(a) Rx(alpha) M = Rz(theta) Tz(-d) Tx(a) Rx(-alpha).
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    wrist_from_base_[i] = MirrorConjugate(wrist_from_base_[i]);
    for (DhRow& row : rows_[i]) {
      row.alpha_rad = -row.alpha_rad;
      row.d_mm = -row.d_mm;
    }
  }
  wrist_marker_in_wrist_ = MirrorPoint(wrist_marker_in_wrist_);
  palm_marker_in_wrist_ = MirrorPoint(palm_marker_in_wrist_);
}

HandModel HandModel::OnSide(Side side) const {
  if (side == side_) return *this;
  return HandModel(shape_, scale_, side);
}

std::array<double, 3> HandModel::PhalanxLengthsMm(Finger f) const {
  const auto& rows = Rows(f);
  if (f == Finger::kThumb) return {rows[3].a_mm, rows[4].a_mm, 0.0};
  return {rows[2].a_mm, rows[3].a_mm, rows[4].a_mm};
}

std::array<double, 3> HandModel::MarkerChainLengthsMm(Finger f) const {
  std::array<double, 3> p = PhalanxLengthsMm(f);
  p[f == Finger::kThumb ? 1 : 2] += tip_marker_offset_mm_;
  return p;
}

double HandModel::FingerLengthMm(Finger f) const {
  const std::array<double, 3> p = PhalanxLengthsMm(f);
  return p[0] + p[1] + p[2];
}

double HandModel::MetacarpalLengthMm(Finger f) const {
  return f == Finger::kThumb ? Rows(f)[1].a_mm : Rows(f)[0].a_mm;
}

}  // namespace handfit
