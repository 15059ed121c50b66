// The three phases of Lien & Huang §3.2 (wrist, fingers II-V, thumb) and the four methods.
// docs/fitter.md explains each step and where it goes beyond the paper.

#include "fitter/fitter.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "core/check.h"
#include "core/units.h"
#include "fitter/pose_prior.h"
#include "fitter/refine.h"
#include "fitter/solution_functions.h"
#include "hand/kinematics.h"

namespace handfit {
namespace {

using Clock = std::chrono::steady_clock;
double MicrosSince(Clock::time_point start) {
  return std::chrono::duration<double, std::micro>(Clock::now() - start).count();
}

constexpr std::array<Finger, 4> kFingersIIToV = {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle};
constexpr int kTipMarker(Finger f) { return kThumbTip + FingerIndex(f); }
// Below this distance of the middle tip from the a-b line the exact wrist's roll is undefined.
constexpr double kMinMiddleOffAxisMm = 1.0;

void SetWrist(const Eigen::Matrix3d& world_from_wrist_rot, const Eigen::Vector3d& t, ReducedPose* pose) {
  const Eigen::Vector3d phi = EulerXyzFromRotation(world_from_wrist_rot);
  (*pose)[kRWristTx] = t.x();
  (*pose)[kRWristTy] = t.y();
  (*pose)[kRWristTz] = t.z();
  (*pose)[kRWristRx] = phi.x();
  (*pose)[kRWristRy] = phi.y();
  (*pose)[kRWristRz] = phi.z();
}

// R = Rx(phi_x) Ry(phi_y) Rz(phi_z) (Eq. 11) from the cosines and sines, written out: the
// wrist search evaluates it often.
Eigen::Matrix3d EulerMatrixCs(double cx, double sx, double cy, double sy, double cz, double sz) {
  Eigen::Matrix3d r;
  r << cy * cz, -cy * sz, sy,                                  //
      sx * sy * cz + cx * sz, -sx * sy * sz + cx * cz, -sx * cy,  //
      -cx * sy * cz + sx * sz, cx * sy * sz + sx * cz, cx * cy;
  return r;
}

Eigen::Matrix3d EulerMatrix(const Eigen::Vector3d& phi) {
  return EulerMatrixCs(std::cos(phi.x()), std::sin(phi.x()), std::cos(phi.y()), std::sin(phi.y()), std::cos(phi.z()),
                       std::sin(phi.z()));
}

// Solutions (cos x, sin x) of A cos(x) + B sin(x) = C, without trigonometric calls; for
// |C| > hypot(A, B), the single x nearest to a solution.
int SolveCosSinPairs(double a, double b, double c, std::array<Eigen::Vector2d, 2>* out) {
  const double rho = std::sqrt(a * a + b * b);  // hot in the paper wrist search; a, b are O(1e4)
  if (rho < 1e-300) {
    (*out)[0] = {1.0, 0.0};
    return 1;
  }
  const double cb = a / rho, sb = b / rho, ratio = c / rho;
  if (ratio >= 1.0 || ratio <= -1.0) {
    const double sign = ratio >= 1.0 ? 1.0 : -1.0;
    (*out)[0] = {sign * cb, sign * sb};
    return 1;
  }
  const double sd = std::sqrt(1.0 - ratio * ratio);
  (*out)[0] = {cb * ratio - sb * sd, sb * ratio + cb * sd};
  (*out)[1] = {cb * ratio + sb * sd, sb * ratio - cb * sd};
  return 2;
}

// A D-H row with cos/sin of its constant alpha precomputed (DhTransform recomputes them): the
// same matrix as DhTransform(row, theta), bit for bit.
struct FastDhRow {
  double a_mm = 0, d_mm = 0, theta_offset_rad = 0, ca = 1, sa = 0;
  FastDhRow() = default;
  explicit FastDhRow(const DhRow& row)
      : a_mm(row.a_mm), d_mm(row.d_mm), theta_offset_rad(row.theta_offset_rad), ca(std::cos(row.alpha_rad)),
        sa(std::sin(row.alpha_rad)) {}
  Eigen::Isometry3d operator()(double q) const {
    const double theta = theta_offset_rad + q;
    const double ct = std::cos(theta), st = std::sin(theta);
    Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
    m.matrix() << ct, -st * ca, st * sa, a_mm * ct,  //
        st, ct * ca, -ct * sa, a_mm * st,            //
        0, sa, ca, d_mm,                             //
        0, 0, 0, 1;
    return m;
  }
};

// Rotation about a unit axis.
Eigen::Matrix3d AxisRotation(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

// A rotation taking unit vector `from` onto unit vector `to`.
Eigen::Matrix3d RotationBetween(const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
  return Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix();
}

// The roots of A cos(x) + B sin(x) = C in (-pi, pi]; for |C| > hypot(A, B), the single x
// nearest to a solution.
std::array<double, 2> SolveCosSin(double a, double b, double c, int* count) {
  const double rho = std::hypot(a, b);
  const double base = std::atan2(b, a);
  if (rho < 1e-300) {
    *count = 1;
    return {0.0, 0.0};
  }
  const double ratio = c / rho;
  if (ratio >= 1.0 || ratio <= -1.0) {
    *count = 1;
    const double x = ratio >= 1.0 ? base : base + kPi;
    return {std::remainder(x, 2 * kPi), 0.0};
  }
  const double d = std::acos(ratio);
  *count = 2;
  return {std::remainder(base + d, 2 * kPi), std::remainder(base - d, 2 * kPi)};
}

// One recorded adjustment step: its name and the pose after it (E computed at the end).
struct StepLog {
  std::vector<const char*> names;  // string literals
  std::vector<ReducedPose> poses;
  void Add(const char* name, const ReducedPose& pose) {
    names.push_back(name);
    poses.push_back(pose);
  }
  void Append(const StepLog& other) {
    names.insert(names.end(), other.names.begin(), other.names.end());
    poses.insert(poses.end(), other.poses.begin(), other.poses.end());
  }
};

struct Measured {
  std::array<Eigen::Vector3d, kNumMarkers> p{};  // working frame (input / hand_scale), mm
  std::array<bool, kNumMarkers> present{};
};

// Outcome of the fingers + thumb phases for one wrist candidate.
struct LimbFit {
  ReducedPose pose;
  std::array<bool, kNumFingers> clamped{};
  double tip_residual_mm = 0.0;  // sum of planar/3-D residuals of the IK (0 for reachable tips)
  StepLog log;
};

}  // namespace

struct HandFitter::Impl {
  HandModel model;
  SolutionFunctions functions;
  std::array<JointLimit, kNumReduced> limits{};
  std::array<Eigen::Isometry3d, kNumFingers> wrist_from_frame1;  // fingers II-V: after the metacarpal row
  Eigen::Vector3d wrist_marker, palm_marker;                     // a, b in W
  ReducedPose initial;                                           // §4.3: fingers II-IV bent
  ReducedPose neutral;                                           // generic's start (fingers)
  // Wrist coarse grid (Eq. 12-13), in W for the initial model.
  std::array<Eigen::Vector3d, kNumFingers> joint1, cross12;
  std::array<double, kNumFingers> weight{};
  // Middle finger flexion plane in W (abduction 0): normal and a point on it.
  Eigen::Vector3d middle_normal, middle_point;
  // Rows evaluated per fit: fingers' MP abduction rows, the thumb's first three rows.
  std::array<FastDhRow, kNumFingers> abd_row;
  std::array<FastDhRow, 3> thumb_rows;
  // phi_z (Fig. 6) condition constants: n = index tip x little tip of the initial model (W),
  // n . (b_W - a_W), b_W - a_W.
  Eigen::Vector3d phi_z_normal, palm_from_wrist_marker;
  double phi_z_rhs = 0.0;

  explicit Impl(const HandModel& m) : model(m), functions(SolutionFunctions::ForModel(m)), limits(ReducedLimits(m)) {
    for (Finger f : kFingersIIToV) {
      const DhRow& meta = model.Rows(f)[0];
      wrist_from_frame1[FingerIndex(f)] = model.WristFromBase(f) * DhTransform(meta, meta.theta_offset_rad);
      const DhRow& abd = model.Rows(f)[1];
      (void)abd;
      assert(abd.a_mm == 0 && abd.d_mm == 0 && std::abs(abd.alpha_rad + kPi / 2) < 1e-12);
    }
    wrist_marker = model.WristMarkerInWrist();
    palm_marker = model.PalmMarkerInWrist();
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      initial[i] = std::clamp(0.0, limits[i].lower, limits[i].upper);
      neutral[i] = std::clamp(0.0, limits[i].lower, limits[i].upper);
    }
    for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing}) {
      initial[ReducedParamsOf(f).flex] = DegToRad(30);
      initial[ReducedParamsOf(f).pip] = DegToRad(45);
    }
    for (Finger f : kAllFingers) {
      neutral[ReducedParamsOf(f).flex] = DegToRad(10);
      neutral[ReducedParamsOf(f).pip] = DegToRad(10);
    }
    neutral[kRThumbCmcRot] = std::clamp(DegToRad(20), limits[kRThumbCmcRot].lower, limits[kRThumbCmcRot].upper);
    ReducedPose at_origin = initial;
    for (int i = 0; i < 6; ++i) at_origin[i] = 0.0;
    const HandKinematics kin = ForwardKinematics(model, ToFull(model, at_origin));
    weight = {0.0, 0.25, 1.0, 0.25, 0.25};  // middle finger weighted most (Eq. 13)
    for (Finger f : kFingersIIToV) {
      const int i = FingerIndex(f);
      joint1[i] = kin.WorldFromFrame(f, 0).translation();
      const Eigen::Vector3d u1 = (kin.markers[kTipMarker(f)] - joint1[i]).normalized();
      const Eigen::Vector3d u2 = (kin.WorldFromFrame(f, 1).translation() - joint1[i]).normalized();
      cross12[i] = u1.cross(u2);  // the little finger is straight: ~0, so it drops out as in the paper
    }
    const Eigen::Isometry3d mp = wrist_from_frame1[FingerIndex(Finger::kMiddle)] *
                                 DhTransform(model.Rows(Finger::kMiddle)[1], model.Rows(Finger::kMiddle)[1].theta_offset_rad);
    middle_normal = mp.linear().col(2);
    middle_point = mp.translation();
    for (Finger f : kFingersIIToV) abd_row[FingerIndex(f)] = FastDhRow(model.Rows(f)[1]);
    for (int k = 0; k < 3; ++k) thumb_rows[k] = FastDhRow(model.Rows(Finger::kThumb)[k]);
    phi_z_normal = kin.markers[kTipMarker(Finger::kIndex)].cross(kin.markers[kTipMarker(Finger::kLittle)]);
    palm_from_wrist_marker = palm_marker - wrist_marker;
    phi_z_rhs = phi_z_normal.dot(palm_from_wrist_marker);
  }

  // ---- wrist phase -------------------------------------------------------------------------

  // U of Eq. (13) for world_from_wrist rotation `r` (translation from marker a).
  double AlignmentU(const Measured& m, const Eigen::Matrix3d& r) const {
    double u = 0.0;
    for (Finger f : kFingersIIToV) {
      const int i = FingerIndex(f);
      if (!m.present[kTipMarker(f)] || weight[i] == 0.0) continue;
      // Measured tip in W: r^T (tip - a) + a_in_W; u3 from the model's joint 1 to it (Eq. 12).
      const Eigen::Vector3d v3 = r.transpose() * (m.p[kTipMarker(f)] - m.p[kWristMarker]) + wrist_marker - joint1[i];
      const double n = v3.norm();
      if (n > 1e-9) u += weight[i] * std::abs(cross12[i].dot(v3)) / n;
    }
    return u;
  }

  // (cos, sin) of phi_z for w = (Rx Ry)^T (b - a): Rz(-z) w = (c wx + s wy, -s wx + c wy, wz), and
  // n . (Rz(-z) w + a_W) = n . b_W; of the two roots, the one pointing Rz(-z) w nearest to b_W - a_W.
  // Leaves *cs_z unchanged when there is no root.
  void PhiZFromRotatedBa(const Eigen::Vector3d& w, Eigen::Vector2d* cs_z) const {
    const Eigen::Vector3d& n = phi_z_normal;
    const double a = n.x() * w.x() + n.y() * w.y();
    const double b = n.x() * w.y() - n.y() * w.x();
    const double c = phi_z_rhs - n.z() * w.z();
    std::array<Eigen::Vector2d, 2> roots;
    const int count = SolveCosSinPairs(a, b, c, &roots);
    const Eigen::Vector3d& target = palm_from_wrist_marker;
    double best_dot = -1e300;
    for (int k = 0; k < count; ++k) {
      const double cr = roots[k].x(), sn = roots[k].y();
      const double dot = (cr * w.x() + sn * w.y()) * target.x() + (-sn * w.x() + cr * w.y()) * target.y() + w.z() * target.z();
      if (dot > best_dot) {
        best_dot = dot;
        *cs_z = roots[k];
      }
    }
  }

  // Fig. 6 adapted to surface markers: phi_z such that the triple product of (model index
  // tip, model little tip, measured b), all from the model wrist, equals the model's own (zero
  // in the paper's hand, whose marker b lies in the palm plane). Closed form: A cos + B sin = C;
  // of its two roots, the one that puts the model's b direction nearest to the measured one.
  // Returns R = Rx Ry Rz(phi_z) for rxy = Rx Ry, and (cos, sin) of phi_z.
  Eigen::Matrix3d SolvePhiZ(const Measured& m, const Eigen::Matrix3d& rxy, Eigen::Vector2d* cs_z) const {
    PhiZFromRotatedBa(rxy.transpose() * (m.p[kPalmMarker] - m.p[kWristMarker]), cs_z);
    Eigen::Matrix3d rz;
    rz << cs_z->x(), -cs_z->y(), 0, cs_z->y(), cs_z->x(), 0, 0, 0, 1;
    return rxy * rz;
  }

  // The wrist search's per-fit constants: SolvePhiZ + AlignmentU for R = Rx Ry Rz(phi_z)
  // without forming R (the search evaluates U ~180 times per fit).
  struct WristSearch {
    Eigen::Vector3d ba;  // measured b - a
    int count = 0;
    std::array<Eigen::Vector3d, 4> d, offset, cross;  // measured tip - a; a_W - joint 1; u1 x u2
    std::array<double, 4> weight{};
  };
  WristSearch PrepareWristSearch(const Measured& m) const {
    WristSearch ws;
    ws.ba = m.p[kPalmMarker] - m.p[kWristMarker];
    for (Finger f : kFingersIIToV) {
      const int i = FingerIndex(f);
      if (!m.present[kTipMarker(f)] || weight[i] == 0.0) continue;
      ws.d[ws.count] = m.p[kTipMarker(f)] - m.p[kWristMarker];
      ws.offset[ws.count] = wrist_marker - joint1[i];
      ws.cross[ws.count] = cross12[i];
      ws.weight[ws.count] = weight[i];
      ++ws.count;
    }
    return ws;
  }
  // U (Eq. 13) at Rx Ry given by cos/sin, phi_z solved as in SolvePhiZ; (cos, sin) of phi_z out.
  double SearchU(const WristSearch& ws, double cx, double sx, double cy, double sy, Eigen::Vector2d* cs_z) const {
    const Eigen::Matrix3d rxy = EulerMatrixCs(cx, sx, cy, sy, 1.0, 0.0);
    PhiZFromRotatedBa(rxy.transpose() * ws.ba, cs_z);
    const double cz = cs_z->x(), sz = cs_z->y();
    double u = 0.0;
    for (int k = 0; k < ws.count; ++k) {
      const Eigen::Vector3d q = rxy.transpose() * ws.d[k];
      const Eigen::Vector3d v = Eigen::Vector3d(cz * q.x() + sz * q.y(), -sz * q.x() + cz * q.y(), q.z()) + ws.offset[k];
      const double n2 = v.squaredNorm();
      if (n2 > 1e-18) u += ws.weight[k] * std::abs(ws.cross[k].dot(v)) / std::sqrt(n2);
    }
    return u;
  }

  // U at (phi_x, phi_y) with phi_z from the palm coplanarity (Fig. 6) solved for that pair;
  // sets phi->z().
  double AlignmentAt(const Measured& m, Eigen::Vector3d* phi) const {
    Eigen::Vector2d cs;
    const Eigen::Matrix3d r = SolvePhiZ(m, EulerMatrix({phi->x(), phi->y(), 0.0}), &cs);
    phi->z() = std::atan2(cs.y(), cs.x());
    return AlignmentU(m, r);
  }

  // Paper §3.2.1: coarse grid over (phi_x, phi_y) minimising U (Eq. 13), then the fine
  // adjustment in small steps. phi_z (Fig. 6) is solved in closed form for every candidate
  // (phi_x, phi_y), so U is always evaluated with the palm in place (docs/fitter.md).
  Eigen::Matrix3d PaperWrist(const Measured& m, int grid_steps, const ReducedPose& fingers, StepLog* log) const {
    const int nx = grid_steps, ny = grid_steps / 2 + 1;
    double best_u = std::numeric_limits<double>::infinity();
    Eigen::Vector3d phi(0, 0, 0);
    int best_ix = 0, best_iy = 0;
    const WristSearch ws = PrepareWristSearch(m);
    // cos/sin of the phi_y samples once per fit (the grid evaluates them nx times).
    std::vector<Eigen::Vector2d> cs_y(static_cast<size_t>(ny));
    for (int iy = 0; iy < ny; ++iy) {
      const double py = -kPi / 2 + kPi * iy / (ny - 1);
      cs_y[static_cast<size_t>(iy)] = {std::cos(py), std::sin(py)};
    }
    for (int ix = 0; ix < nx; ++ix) {
      const double px = -kPi + 2 * kPi * ix / nx;
      const double cx = std::cos(px), sx = std::sin(px);
      for (int iy = 0; iy < ny; ++iy) {
        const Eigen::Vector2d& cy = cs_y[static_cast<size_t>(iy)];
        Eigen::Vector2d cs;
        const double u = SearchU(ws, cx, sx, cy.x(), cy.y(), &cs);
        if (u < best_u) {
          best_u = u;
          best_ix = ix;
          best_iy = iy;
        }
      }
    }
    phi = {-kPi + 2 * kPi * best_ix / nx, -kPi / 2 + kPi * best_iy / (ny - 1), 0.0};
    best_u = AlignmentAt(m, &phi);
    ReducedPose snapshot = fingers;
    auto record = [&](const char* name) {
      const Eigen::Matrix3d r_phi = EulerMatrix(phi);
      SetWrist(r_phi, WristTranslation(m, r_phi), &snapshot);
      if (log != nullptr) log->Add(name, snapshot);
    };
    record("wrist_coarse");
    // Fine adjustment: rotate by small deviations (pattern search with halving steps) while U
    // decreases, down to 0.1 deg. Each candidate changes one angle: one sincos per candidate
    // (the cos/sin of the current angles are kept), phi_z's angle only for the accepted one.
    const double grid_step = 2 * kPi / nx;
    double u = best_u;
    std::array<Eigen::Vector2d, 2> cs_phi = {Eigen::Vector2d(std::cos(phi.x()), std::sin(phi.x())),
                                             Eigen::Vector2d(std::cos(phi.y()), std::sin(phi.y()))};
    Eigen::Vector2d cs_z_best(std::cos(phi.z()), std::sin(phi.z()));
    bool moved = false;
    for (double step = 0.5 * grid_step; step > DegToRad(0.1); step *= 0.5) {
      bool improved = true;
      for (int pass = 0; pass < 3 && improved; ++pass) {
        improved = false;
        for (int axis = 0; axis < 2; ++axis) {
          for (double sign : {1.0, -1.0}) {
            const double angle = phi[axis] + sign * step;
            std::array<Eigen::Vector2d, 2> cs = cs_phi;
            cs[axis] = {std::cos(angle), std::sin(angle)};
            Eigen::Vector2d cs_z;
            const double cu = SearchU(ws, cs[0].x(), cs[0].y(), cs[1].x(), cs[1].y(), &cs_z);
            if (cu < u) {
              u = cu;
              phi[axis] = angle;
              cs_phi = cs;
              cs_z_best = cs_z;
              moved = true;
              improved = true;
              break;
            }
          }
        }
      }
    }
    if (moved) phi.z() = std::atan2(cs_z_best.y(), cs_z_best.x());
    record("wrist_fine_phi_z");
    return EulerMatrix(phi);
  }

  Eigen::Vector3d WristTranslation(const Measured& m, const Eigen::Matrix3d& r) const {
    return m.p[kWristMarker] - r * wrist_marker;
  }

  // Exact wrist (beyond the paper): R maps the model a->b direction onto the measured one and
  // puts the measured middle tip in the middle finger's flexion plane. Up to two solutions.
  std::vector<Eigen::Matrix3d> ExactWrist(const Measured& m) const {
    const Eigen::Vector3d u_w = (palm_marker - wrist_marker).normalized();
    const Eigen::Vector3d u_m = (m.p[kPalmMarker] - m.p[kWristMarker]).normalized();
    const Eigen::Matrix3d r0 = RotationBetween(u_w, u_m);
    const Eigen::Vector3d v = r0 * middle_normal;
    const Eigen::Vector3d d = m.p[kMiddleTip] - m.p[kWristMarker];
    // (Rot(u_m, psi) v) . d + n . (a_W - mp_point) = 0.
    const double vu = v.dot(u_m);
    const Eigen::Vector3d v_perp = v - vu * u_m;
    const double a = v_perp.dot(d), b = u_m.cross(v).dot(d);
    const double c = -middle_normal.dot(wrist_marker - middle_point) - vu * u_m.dot(d);
    int count = 0;
    const std::array<double, 2> psi = SolveCosSin(a, b, c, &count);
    std::vector<Eigen::Matrix3d> out;
    for (int k = 0; k < count; ++k) out.push_back(AxisRotation(u_m, psi[k]) * r0);
    return out;
  }

  // ---- finger phase -----------------------------------------------------------------------

  // Fits finger f (II-V) to the measured tip `tip_w` (in W). Returns the residual, mm.
  double FitFinger(Finger f, const Eigen::Vector3d& tip_w, bool exact_ik, ReducedPose* pose, bool* clamped,
                   bool abduction_only, ReducedPose* before_adjust = nullptr) const {
    const FingerReducedParams fp = ReducedParamsOf(f);
    const int i = FingerIndex(f);
    const Eigen::Vector3d p1 = wrist_from_frame1[i].inverse() * tip_w;
    double abd = 0.0;
    if (fp.abd >= 0) {
      // Eq. (15), Fig. 7: the abduction that turns the flexion plane onto the tip, in closed form.
      const JointLimit& lim = limits[fp.abd];
      const double a0 = std::atan2(p1.y(), p1.x());
      const double a1 = std::remainder(a0 + kPi, 2 * kPi);
      auto dist = [&lim](double x) { return x < lim.lower ? lim.lower - x : (x > lim.upper ? x - lim.upper : 0.0); };
      abd = dist(a0) <= dist(a1) ? a0 : a1;
      if (dist(abd) > 1e-9) *clamped = true;
      abd = std::clamp(abd, lim.lower, lim.upper);
      (*pose)[fp.abd] = abd;
    }
    if (abduction_only) return 0.0;
    // Eq. (16)-(17): the tip in the MP frame.
    const Eigen::Isometry3d wrist_from_mp =
        wrist_from_frame1[i] * abd_row[i](abd);
    const Eigen::Vector3d p_mp = wrist_from_mp.inverse() * tip_w;
    return SolvePlanar(f, p_mp, exact_ik, fp, pose, clamped, before_adjust);
  }

  // (r, eta) -> (theta2, theta3) by the exact solver, or by the regression with the paper's
  // forward-kinematics fine adjustment. Returns the 3-D residual to `p_mp`, mm.
  double SolvePlanar(Finger f, const Eigen::Vector3d& p_mp, bool exact_ik, const FingerReducedParams& fp,
                     ReducedPose* pose, bool* clamped, ReducedPose* before_adjust = nullptr) const {
    PlanarIkResult ik;
    if (exact_ik) {
      ik = ExactPlanarIk(model, f, p_mp.x(), p_mp.y());
    } else {
      const REta re = REtaFromTip(p_mp.x(), p_mp.y());
      ik = functions.Solve(f, re.r_mm, re.eta_deg, model.scale().uniform / functions.fitted_scale());
      if (before_adjust != nullptr) {
        (*before_adjust)[fp.flex] = ik.theta2_rad;
        (*before_adjust)[fp.pip] = ik.theta3_rad;
      }
      FineAdjust(f, p_mp, fp, &ik);
    }
    if (ik.clamped) *clamped = true;
    (*pose)[fp.flex] = ik.theta2_rad;
    (*pose)[fp.pip] = ik.theta3_rad;
    const Eigen::Vector3d tip = TipMarkerInMpFrame(model, f, Flex(f, ik.theta2_rad, ik.theta3_rad));
    return (tip - p_mp).norm();
  }

  std::array<double, 3> Flex(Finger f, double t2, double t3) const {
    return {t2, t3, f == Finger::kThumb ? 0.0 : model.constraints().dip_from_pip * t3};
  }

  // §3.2.2.4 (2): forward kinematics relocates the finger so that its tip comes as close as
  // possible to the measured one: three Gauss-Newton steps on the planar chain (analytic 2x2
  // Jacobian), within the joint ranges.
  void FineAdjust(Finger f, const Eigen::Vector3d& p_mp, const FingerReducedParams& fp, PlanarIkResult* ik) const {
    const JointLimit& l2 = limits[fp.flex];
    const JointLimit& l3 = limits[fp.pip];
    const std::array<double, 3> len = model.MarkerChainLengthsMm(f);
    const double kappa = f == Finger::kThumb ? 1.0 : 1.0 + model.constraints().dip_from_pip;
    // Link directions at (t2, t3); the accepted step's directions are reused by the next step.
    std::array<Eigen::Vector2d, 3> e;
    auto directions = [kappa](double t2, double t3, std::array<Eigen::Vector2d, 3>* out) {
      const double p1 = t2, p2 = t2 + t3, p3 = t2 + kappa * t3;
      (*out)[0] = {std::cos(p1), std::sin(p1)};
      (*out)[1] = {std::cos(p2), std::sin(p2)};
      (*out)[2] = {std::cos(p3), std::sin(p3)};
    };
    directions(ik->theta2_rad, ik->theta3_rad, &e);
    for (int it = 0; it < 3; ++it) {
      const double t2 = ik->theta2_rad, t3 = ik->theta3_rad;
      const Eigen::Vector2d& e1 = e[0];
      const Eigen::Vector2d& e2 = e[1];
      const Eigen::Vector2d& e3 = e[2];
      const Eigen::Vector2d tip = len[0] * e1 + len[1] * e2 + len[2] * e3;
      Eigen::Matrix2d j;
      j.col(0) = Eigen::Vector2d(-tip.y(), tip.x());
      j.col(1) = len[1] * Eigen::Vector2d(-e2.y(), e2.x()) + kappa * len[2] * Eigen::Vector2d(-e3.y(), e3.x());
      const Eigen::Vector2d err = tip - p_mp.head<2>();
      Eigen::Matrix2d h = j.transpose() * j;
      h.diagonal() += Eigen::Vector2d::Constant(1e-9 * (1.0 + h.trace()));
      const Eigen::Vector2d delta = -h.ldlt().solve(j.transpose() * err);
      const double n2 = std::clamp(t2 + delta.x(), l2.lower, l2.upper);
      const double n3 = std::clamp(t3 + delta.y(), l3.lower, l3.upper);
      std::array<Eigen::Vector2d, 3> e_new;
      directions(n2, n3, &e_new);
      const Eigen::Vector2d moved = len[0] * e_new[0] + len[1] * e_new[1] + len[2] * e_new[2];
      if ((moved - p_mp.head<2>()).squaredNorm() >= err.squaredNorm()) break;  // keep the closer pose
      ik->theta2_rad = n2;
      ik->theta3_rad = n3;
      e = e_new;
    }
  }

  // ---- thumb phase ------------------------------------------------------------------------

  // W from the thumb's MP frame (frame 3) as a function of theta0 alone (Eq. 18 couplings).
  Eigen::Isometry3d ThumbMpFrame(double theta0) const {
    const HandConstraints& c = model.constraints();
    return model.WristFromBase(Finger::kThumb) * thumb_rows[0](theta0) *
           thumb_rows[1](c.thumb_cmc_slope * theta0 + c.thumb_cmc_intercept_rad) *
           thumb_rows[2](c.thumb_mcp_abd_from_cmc_rot * theta0);
  }

  // Coplanarity of the thumb tip with the thumb's flexion plane: signed distance, mm.
  double ThumbPlaneDistance(double theta0, const Eigen::Vector3d& tip_w) const {
    const Eigen::Isometry3d mp = ThumbMpFrame(theta0);
    return mp.linear().col(2).dot(tip_w - mp.translation());  // z of the tip in the MP frame
  }

  // theta0 by the coplanar constraint (§3.2.2.5 step 1), theta1 and MP abduction from it
  // (Eq. 18, constraint 5), theta2/theta3 by the thumb's solution functions or exactly.
  double FitThumb(const Eigen::Vector3d& tip_w, bool exact_ik, ReducedPose* pose, bool* clamped, StepLog* log) const {
    const JointLimit& lim = limits[kRThumbCmcRot];
    constexpr int kScan = 8;
    std::array<double, kScan + 1> xs{}, gs{};
    for (int k = 0; k <= kScan; ++k) {
      xs[k] = lim.lower + (lim.upper - lim.lower) * k / kScan;
      gs[k] = ThumbPlaneDistance(xs[k], tip_w);
    }
    std::vector<double> candidates;
    for (int k = 0; k < kScan; ++k) {
      if (gs[k] == 0.0) candidates.push_back(xs[k]);
      if ((gs[k] < 0) != (gs[k + 1] < 0) && gs[k + 1] != 0.0) {
        // Illinois regula falsi on the bracket.
        double a = xs[k], b = xs[k + 1], fa = gs[k], fb = gs[k + 1];
        int side = 0;
        for (int it = 0; it < 60 && std::abs(b - a) > 1e-15; ++it) {
          const double x = (a * fb - b * fa) / (fb - fa);
          const double fx = ThumbPlaneDistance(x, tip_w);
          if (fx == 0.0) {
            a = b = x;
            break;
          }
          if ((fx < 0) == (fb < 0)) {
            b = x;
            fb = fx;
            if (side == -1) fa *= 0.5;
            side = -1;
          } else {
            a = x;
            fa = fx;
            if (side == 1) fb *= 0.5;
            side = 1;
          }
          if (std::abs(fx) < 1e-13) {
            a = b = x;
            break;
          }
        }
        candidates.push_back(std::abs(fa) < std::abs(fb) ? a : b);
      }
    }
    if (gs[kScan] == 0.0) candidates.push_back(xs[kScan]);
    if (candidates.empty()) {
      // No exact coplanarity within the range: the scan minimum of |distance|, refined by
      // golden-section search on the neighbouring intervals. Reported as clamped.
      int k_best = 0;
      for (int k = 1; k <= kScan; ++k) {
        if (std::abs(gs[k]) < std::abs(gs[k_best])) k_best = k;
      }
      double a = xs[std::max(k_best - 1, 0)], b = xs[std::min(k_best + 1, kScan)];
      const double gr = 0.5 * (std::sqrt(5.0) - 1);
      for (int it = 0; it < 60 && b - a > 1e-12; ++it) {
        const double x1 = b - gr * (b - a), x2 = a + gr * (b - a);
        if (std::abs(ThumbPlaneDistance(x1, tip_w)) < std::abs(ThumbPlaneDistance(x2, tip_w))) b = x2; else a = x1;
      }
      candidates.push_back(0.5 * (a + b));
      *clamped = true;
    }
    // Several roots: keep the one whose planar IK reaches the tip best.
    const FingerReducedParams fp = ReducedParamsOf(Finger::kThumb);
    double best_res = std::numeric_limits<double>::infinity();
    ReducedPose best_pose = *pose;
    bool best_clamped = false;
    for (double theta0 : candidates) {
      ReducedPose cand = *pose;
      cand[kRThumbCmcRot] = theta0;
      bool cand_clamped = false;
      const Eigen::Vector3d p_mp = ThumbMpFrame(theta0).inverse() * tip_w;
      const double res = SolvePlanar(Finger::kThumb, p_mp, true, fp, &cand, &cand_clamped);
      if (res < best_res - 1e-9) {
        best_res = res;
        best_pose = cand;
        best_clamped = cand_clamped;
      }
    }
    ReducedPose cmc_only = *pose;
    cmc_only[kRThumbCmcRot] = best_pose[kRThumbCmcRot];
    if (log != nullptr) log->Add("thumb_cmc", cmc_only);
    if (exact_ik) {
      *pose = best_pose;
      if (best_clamped) *clamped = true;
    } else {
      *pose = cmc_only;
      ReducedPose regression = cmc_only;
      const Eigen::Vector3d p_mp = ThumbMpFrame(cmc_only[kRThumbCmcRot]).inverse() * tip_w;
      best_res = SolvePlanar(Finger::kThumb, p_mp, false, fp, pose, clamped, &regression);
      if (log != nullptr) log->Add("thumb_ik", regression);
    }
    if (log != nullptr) log->Add(exact_ik ? "thumb_ik" : "thumb_fk_adjust", *pose);
    return best_res;
  }

  // Tip marker sites c-g of `pose` (working frame) through the fitter's own chains: W from the
  // MP frame times the planar tip-marker chain. Agrees with ForwardKinematics' markers to
  // rounding (tests/fitter/fitter_test.cc) at a fraction of its cost; used for E(j).
  // `previous` (optional): the pose of the previous call and its tips in W; fingers (and the
  // wrist rotation) whose parameters did not change are reused. Successive E(j) steps change
  // one phase's parameters at a time.
  struct TipCache {
    bool valid = false;
    ReducedPose pose;
    Eigen::Matrix3d r;
    std::array<Eigen::Vector3d, kNumFingers> in_w;
  };
  std::array<Eigen::Vector3d, kNumFingers> TipMarkers(const ReducedPose& pose, TipCache* cache = nullptr) const {
    TipCache local;
    TipCache& c = cache != nullptr ? *cache : local;
    auto same = [&c, &pose](int idx) { return idx < 0 || c.pose[idx] == pose[idx]; };
    if (!(c.valid && same(kRWristRx) && same(kRWristRy) && same(kRWristRz))) {
      c.r = RotationFromEulerXyz({pose[kRWristRx], pose[kRWristRy], pose[kRWristRz]});
    }
    const Eigen::Vector3d t(pose[kRWristTx], pose[kRWristTy], pose[kRWristTz]);
    std::array<Eigen::Vector3d, kNumFingers> out;
    for (Finger f : kAllFingers) {
      const FingerReducedParams fp = ReducedParamsOf(f);
      const int i = FingerIndex(f);
      if (!(c.valid && same(fp.abd) && same(fp.flex) && same(fp.pip))) {
        const Eigen::Vector3d planar = TipMarkerInMpFrame(model, f, Flex(f, pose[fp.flex], pose[fp.pip]));
        c.in_w[i] = f == Finger::kThumb ? ThumbMpFrame(pose[kRThumbCmcRot]) * planar
                                        : wrist_from_frame1[i] * (abd_row[i](fp.abd >= 0 ? pose[fp.abd] : 0.0) * planar);
      }
      out[i] = c.r * c.in_w[i] + t;
    }
    c.pose = pose;
    c.valid = true;
    return out;
  }

  // The exact wrist when the middle tip is on the a-b line (Fit): the a->b direction as in
  // ExactWrist, the roll about it that minimises the marker cost with every finger re-solved by
  // the exact IK: a scan in 10 deg steps, then golden-section search within +-10 deg of the best.
  Eigen::Matrix3d RollScanWrist(const Measured& m) const {
    const Eigen::Vector3d u_m = (m.p[kPalmMarker] - m.p[kWristMarker]).normalized();
    const Eigen::Matrix3d r0 = RotationBetween((palm_marker - wrist_marker).normalized(), u_m);
    auto cost_at = [&](double psi) {
      const Eigen::Matrix3d r = AxisRotation(u_m, psi) * r0;
      LimbFit lf = FitFingers(m, r, WristTranslation(m, r), initial, true);
      FitThumbPhase(m, true, &lf);
      return MarkerCost(m, lf.pose);
    };
    constexpr int kSteps = 36;
    double best_psi = 0.0, best_cost = std::numeric_limits<double>::infinity();
    for (int k = 0; k < kSteps; ++k) {
      const double psi = 2 * kPi * k / kSteps;
      const double c = cost_at(psi);
      if (c < best_cost) {
        best_cost = c;
        best_psi = psi;
      }
    }
    double lo = best_psi - 2 * kPi / kSteps, hi = best_psi + 2 * kPi / kSteps;
    const double gr = 0.5 * (std::sqrt(5.0) - 1);
    double x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo);
    double c1 = cost_at(x1), c2 = cost_at(x2);
    for (int it = 0; it < 24; ++it) {
      if (c1 < c2) {
        hi = x2;
        x2 = x1;
        c2 = c1;
        x1 = hi - gr * (hi - lo);
        c1 = cost_at(x1);
      } else {
        lo = x1;
        x1 = x2;
        c1 = c2;
        x2 = lo + gr * (hi - lo);
        c2 = cost_at(x2);
      }
    }
    const double psi = std::min(c1, c2) < best_cost ? (c1 < c2 ? x1 : x2) : best_psi;
    return AxisRotation(u_m, psi) * r0;
  }

  // 0.5 * sum of squared marker residuals of `pose` (the refined cost), mm^2, through the fitter's
  // own tip chains (TipMarkers) and the two palm sites: the forward kinematics' value to rounding.
  double MarkerCost(const Measured& m, const ReducedPose& pose) const {
    const std::array<Eigen::Vector3d, kNumFingers> tips = TipMarkers(pose);
    const Eigen::Matrix3d r = RotationFromEulerXyz({pose[kRWristRx], pose[kRWristRy], pose[kRWristRz]});
    const Eigen::Vector3d t(pose[kRWristTx], pose[kRWristTy], pose[kRWristTz]);
    double cost = 0.0;
    if (m.present[kWristMarker]) cost += 0.5 * (r * wrist_marker + t - m.p[kWristMarker]).squaredNorm();
    if (m.present[kPalmMarker]) cost += 0.5 * (r * palm_marker + t - m.p[kPalmMarker]).squaredNorm();
    for (Finger f : kAllFingers) {
      if (m.present[kTipMarker(f)]) cost += 0.5 * (tips[FingerIndex(f)] - m.p[kTipMarker(f)]).squaredNorm();
    }
    return cost;
  }

  // The alternative starts of the refined least squares (docs/fitter.md, "Multi-start"), the
  // `count` of lowest marker cost: every exact wrist candidate rolled about the measured a-b line
  // by k x 30 deg (k = 0..11), fingers II-V and the thumb re-solved by the exact IK for that
  // wrist; `primary` (the exact fit, already a start) is left out. Deterministic.
  std::vector<ReducedPose> AlternativeStarts(const Measured& m, const std::vector<Eigen::Matrix3d>& wrists,
                                             const ReducedPose& primary, int count) const {
    const Eigen::Matrix3d r_primary =
        RotationFromEulerXyz({primary[kRWristRx], primary[kRWristRy], primary[kRWristRz]});
    const Eigen::Vector3d axis = (m.p[kPalmMarker] - m.p[kWristMarker]).normalized();
    std::vector<std::pair<double, ReducedPose>> candidates;
    for (size_t w = 0; w < wrists.size(); ++w) {
      for (int k = 0; k < 12; ++k) {
        const Eigen::Matrix3d r = AxisRotation(axis, DegToRad(30.0 * k)) * wrists[w];
        if ((r - r_primary).lpNorm<Eigen::Infinity>() < 1e-9) continue;
        LimbFit lf = FitFingers(m, r, WristTranslation(m, r), initial, true);
        FitThumbPhase(m, true, &lf);
        candidates.emplace_back(MarkerCost(m, lf.pose), lf.pose);
      }
    }
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const auto& x, const auto& y) { return x.first < y.first; });
    std::vector<ReducedPose> out;
    for (size_t i = 0; i < candidates.size() && static_cast<int>(out.size()) < count; ++i) out.push_back(candidates[i].second);
    return out;
  }

  // Fingers II-V for a fixed wrist (abduction, then IK).
  LimbFit FitFingers(const Measured& m, const Eigen::Matrix3d& r, const Eigen::Vector3d& t, const ReducedPose& start,
                     bool exact_ik) const {
    LimbFit out;
    out.pose = start;
    SetWrist(r, t, &out.pose);
    std::array<Eigen::Vector3d, kNumFingers> tip_w;
    for (Finger f : kFingersIIToV) tip_w[FingerIndex(f)] = r.transpose() * (m.p[kTipMarker(f)] - t);
    for (Finger f : kFingersIIToV) {
      if (m.present[kTipMarker(f)]) {
        FitFinger(f, tip_w[FingerIndex(f)], exact_ik, &out.pose, &out.clamped[FingerIndex(f)], true);
      }
    }
    out.log.Add("mp_abduction", out.pose);
    ReducedPose regression = out.pose;
    for (Finger f : kFingersIIToV) {
      if (m.present[kTipMarker(f)]) {
        out.tip_residual_mm += FitFinger(f, tip_w[FingerIndex(f)], exact_ik, &out.pose, &out.clamped[FingerIndex(f)],
                                         false, &regression);
      }
    }
    if (!exact_ik) out.log.Add("finger_ik", regression);
    out.log.Add(exact_ik ? "finger_ik" : "finger_fk_adjust", out.pose);
    return out;
  }

  void FitThumbPhase(const Measured& m, bool exact_ik, LimbFit* limbs) const {
    if (!m.present[kThumbTip]) return;
    const Eigen::Matrix3d r = RotationFromEulerXyz(
        {limbs->pose[kRWristRx], limbs->pose[kRWristRy], limbs->pose[kRWristRz]});
    const Eigen::Vector3d t(limbs->pose[kRWristTx], limbs->pose[kRWristTy], limbs->pose[kRWristTz]);
    const Eigen::Vector3d tip_w = r.transpose() * (m.p[kThumbTip] - t);
    limbs->tip_residual_mm += FitThumb(tip_w, exact_ik, &limbs->pose, &limbs->clamped[0], &limbs->log);
  }
};

// ---- options, names ----------------------------------------------------------------------

FitMethod FitMethodFromName(const std::string& name) {
  for (FitMethod m : kAllFitMethods) {
    if (FitMethodName(m) == name) return m;
  }
  throw std::invalid_argument("unknown fit method '" + name + "' (allowed: paper, exact, refined, generic)");
}

std::string FitMethodName(FitMethod method) {
  switch (method) {
    case FitMethod::kPaper: return "paper";
    case FitMethod::kExact: return "exact";
    case FitMethod::kRefined: return "refined";
    case FitMethod::kGeneric: return "generic";
  }
  return "unknown";
}

std::string FitStatusName(FitStatus status) {
  switch (status) {
    case FitStatus::kOk: return "ok";
    case FitStatus::kClamped: return "clamped";
    case FitStatus::kPartial: return "partial";
    case FitStatus::kFailed: return "failed";
  }
  return "unknown";
}

void FingerPrior::Check() const {
  HANDFIT_CHECK(!templates.empty(), "finger prior: no template poses");
  HANDFIT_CHECK(names.empty() || names.size() == templates.size(),
                "finger prior: " << names.size() << " names for " << templates.size() << " templates");
  for (size_t i = 0; i < templates.size(); ++i) {
    HANDFIT_CHECK(templates[i].AllFinite(), "finger prior: template " << i << " has a non-finite angle");
  }
  HANDFIT_CHECK(std::isfinite(sigma_deg) && sigma_deg > 0 && sigma_deg <= 90,
                "finger prior: sigma " << sigma_deg << " deg outside (0, 90]");
  HANDFIT_CHECK(std::isfinite(marker_noise_mm) && marker_noise_mm > 0,
                "finger prior: marker noise " << marker_noise_mm << " mm must be > 0 and finite");
  HANDFIT_CHECK(std::isfinite(uniform_weight) && uniform_weight >= 0 && uniform_weight < 1,
                "finger prior: uniform weight " << uniform_weight << " outside [0, 1)");
}

void PosePrior::Check() const {
  HANDFIT_CHECK(mean.AllFinite(), "pose prior: the mean pose has a non-finite value");
  HANDFIT_CHECK(information.allFinite(), "pose prior: the information matrix has a non-finite entry");
  HANDFIT_CHECK(information.isApprox(information.transpose(), 1e-9) || information.isZero(),
                "pose prior: the information matrix is not symmetric");
  // The pivoted LDL^T keeps the inertia (Sylvester): D has a negative entry iff the matrix has a
  // negative eigenvalue. Cheaper than the eigen-decomposition ToParameterPrior does anyway.
  using Matrix = Eigen::Matrix<double, kNumReduced, kNumReduced>;
  const double smallest = Eigen::LDLT<Matrix>(information).vectorD().minCoeff();
  HANDFIT_CHECK(smallest >= -1e-9 * std::max(1.0, information.cwiseAbs().maxCoeff()),
                "pose prior: the information matrix is not positive semi-definite (pivot " << smallest << ")");
  HANDFIT_CHECK(std::isfinite(marker_noise_mm) && marker_noise_mm > 0,
                "pose prior: marker noise " << marker_noise_mm << " mm must be > 0 and finite");
  HANDFIT_CHECK(std::isfinite(gate_chi2) && gate_chi2 > 0, "pose prior: gate " << gate_chi2 << " must be > 0");
}

void FitOptions::Check() const {
  if (hand_scale.has_value()) {
    HANDFIT_CHECK(std::isfinite(*hand_scale) && *hand_scale >= 0.5 && *hand_scale <= 2.0,
                  "hand scale " << *hand_scale << " outside [0.5, 2]");
  }
  HANDFIT_CHECK(wrist_grid_steps >= 4 && wrist_grid_steps <= 720,
                "wrist grid steps " << wrist_grid_steps << " outside [4, 720]");
  HANDFIT_CHECK(max_solver_iterations >= 1 && max_solver_iterations <= 100000,
                "max solver iterations " << max_solver_iterations << " outside [1, 100000]");
  HANDFIT_CHECK(refine_starts >= 1 && refine_starts <= 64, "refine starts " << refine_starts << " outside [1, 64]");
  HANDFIT_CHECK(std::isfinite(refine_retry_rms_mm) && refine_retry_rms_mm >= 0,
                "refine retry rms " << refine_retry_rms_mm << " mm is negative or not finite");
  if (finger_prior.has_value()) {
    HANDFIT_CHECK(method == FitMethod::kRefined,
                  "a finger prior needs method 'refined', not '" << FitMethodName(method) << "'");
    finger_prior->Check();
  }
  if (pose_prior.has_value()) {
    HANDFIT_CHECK(method == FitMethod::kRefined,
                  "a pose prior needs method 'refined', not '" << FitMethodName(method) << "'");
    HANDFIT_CHECK(!finger_prior.has_value(), "a pose prior and a finger prior cannot be combined");
    pose_prior->Check();
  }
}

std::string FitResult::Summary() const {
  double max_tip = 0.0;
  for (double d : tip_distance_mm) max_tip = std::max(max_tip, d);
  std::ostringstream s;
  s << FitStatusName(status) << " method=" << FitMethodName(method) << " E=" << error_rate
    << " max_tip_mm=" << max_tip << " iterations=" << iterations << " time_us=" << time.total_us;
  if (!message.empty()) s << " (" << message << ")";
  return s.str();
}

namespace {

struct PriorFit {
  LeastSquaresFit ls;
  int component = -1;  // -1: uniform
  int iterations = 0;  // of the template solves
};

// The MAP of (pose, component) under `prior` (FitOptions::finger_prior). `plain` is the least
// squares without a prior: the uniform component's fit. Each template's fit is the least squares
// with its Gaussian prior from `plain`. The negative log posteriors, in units of the marker noise
// variance, differ by the components' normalisers: the Gaussian's (7 log(2 pi sigma^2) over the 14
// finger parameters; its truncation by the limits is ignored) against the uniform's log of the
// limits' box volume, each less the log of its weight. Markers and sigma in the model's units.
PriorFit FitWithFingerPrior(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                            const std::array<bool, kNumMarkers>& present, const FingerPrior& prior,
                            double marker_noise, const LeastSquaresFit& plain, int max_iterations) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  const double sigma = DegToRad(prior.sigma_deg);
  const double noise_var = marker_noise * marker_noise;
  constexpr int kNumFingerParams = kNumReduced - kRThumbCmcRot;
  double log_volume = 0;
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) log_volume += std::log(limits[i].upper - limits[i].lower);
  const double template_weight = (1.0 - prior.uniform_weight) / static_cast<double>(prior.templates.size());
  const double gaussian_const =
      0.5 * kNumFingerParams * std::log(2 * kPi * sigma * sigma) - std::log(template_weight);
  PriorFit best{plain, -1, 0};
  double best_cost = std::numeric_limits<double>::infinity();
  if (prior.uniform_weight > 0) best_cost = plain.final_cost / noise_var + log_volume - std::log(prior.uniform_weight);
  ParameterPrior gaussian;
  for (int i = kRThumbCmcRot; i < kNumReduced; ++i) gaussian.weight(i, i) = marker_noise / sigma;
  for (size_t k = 0; k < prior.templates.size(); ++k) {
    try {
      gaussian.mean = ToReduced(model, prior.templates[k], 1e-6);
    } catch (const std::invalid_argument& e) {  // a bad option: tier 1, named
      throw std::invalid_argument("finger prior: template " +
                                  (prior.names.empty() ? std::to_string(k) : "'" + prior.names[k] + "'") + ": " +
                                  e.what());
    }
    RefineTerms terms;
    terms.prior = &gaussian;
    const LeastSquaresFit ls = RefineLeastSquares(model, measured, present, plain.pose, max_iterations, terms);
    best.iterations += ls.iterations;
    const double cost = ls.final_cost / noise_var + gaussian_const;
    if (cost < best_cost) {
      best_cost = cost;
      best.ls = ls;
      best.component = static_cast<int>(k);
    }
  }
  return best;
}

}  // namespace

// ---- HandFitter ----------------------------------------------------------------------------

HandFitter::HandFitter(const HandModel& model) : impl_(std::make_unique<Impl>(model)) {}
HandFitter::~HandFitter() = default;
HandFitter::HandFitter(HandFitter&&) noexcept = default;
HandFitter& HandFitter::operator=(HandFitter&&) noexcept = default;
const HandModel& HandFitter::model() const { return impl_->model; }
const SolutionFunctions& HandFitter::solution_functions() const { return impl_->functions; }

namespace {

// E of Eq. (20) from the fitted tip marker sites (thumb..little).
double ErrorRate(const HandModel& model, const std::array<Eigen::Vector3d, kNumFingers>& tips, const Measured& m,
                 std::array<double, kNumFingers>* tip_distance) {
  double num = 0.0, den = 0.0;
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    const double d = m.present[kTipMarker(f)] ? (tips[i] - m.p[kTipMarker(f)]).norm() : 0.0;
    if (tip_distance != nullptr) (*tip_distance)[i] = d;
    if (!m.present[kTipMarker(f)]) continue;
    num += d;
    den += model.FingerLengthMm(f);
  }
  return den > 0 ? num / den : 0.0;
}

}  // namespace

std::optional<double> EstimateHandScale(const HandModel& model, const MarkerSet& markers) {
  const auto& a = markers.position_mm[kWristMarker];
  const auto& b = markers.position_mm[kPalmMarker];
  if (!a || !b || !a->allFinite() || !b->allFinite()) return std::nullopt;
  const double model_ab = (model.PalmMarkerInWrist() - model.WristMarkerInWrist()).norm();
  const double s = (*b - *a).norm() / model_ab;
  if (!std::isfinite(s) || s <= 0) return std::nullopt;
  return std::clamp(s, 0.5, 2.0) * 1.0;
}

FitResult HandFitter::Fit(const MarkerSet& markers, const FitOptions& options) const {
  options.Check();
  const Clock::time_point t_start = Clock::now();
  const Impl& im = *impl_;
  FitResult result;
  result.method = options.method;
  result.hand_scale = im.model.scale().uniform;
  for (auto& p : result.fitted_markers) p.setZero();
  for (auto& p : result.keypoints) p.setZero();
  result.pose = HandPose();

  // Markers: missing or non-finite ones are left out and named.
  Measured m;
  std::vector<std::string> missing;
  for (int i = 0; i < kNumMarkers; ++i) {
    const auto& p = markers.position_mm[i];
    m.present[i] = p.has_value() && p->allFinite();
    if (!m.present[i]) missing.push_back(MarkerNames()[i]);
  }
  auto fail = [&](const std::string& why) {
    result.status = FitStatus::kFailed;
    result.message = why;
    result.time.total_us = MicrosSince(t_start);
    return result;
  };
  for (int req : {kWristMarker, kPalmMarker, kMiddleTip}) {
    if (!m.present[req]) {
      return fail("marker '" + MarkerNames()[req] +
                  "' is missing or not finite: the wrist fit needs the wrist, palm and middle markers (the middle "
                  "fingertip alone fixes the roll about the wrist-palm axis)");
    }
  }
  // Hand scale: the model scaled by s is the model fitted to markers / s (angles unchanged).
  double s = 1.0;
  if (options.auto_hand_scale) {
    const std::optional<double> est = EstimateHandScale(im.model, markers);
    s = est.value_or(1.0);
  } else if (options.hand_scale.has_value()) {
    s = *options.hand_scale / im.model.scale().uniform;
  }
  const double effective = im.model.scale().uniform * s;
  if (!(effective >= 0.5 && effective <= 2.0)) {
    return fail(StrCat("hand scale ", effective, " outside [0.5, 2]"));
  }
  result.hand_scale = effective;
  for (int i = 0; i < kNumMarkers; ++i) m.p[i] = m.present[i] ? Eigen::Vector3d(*markers.position_mm[i] / s) : Eigen::Vector3d::Zero();

  const double ab = (m.p[kPalmMarker] - m.p[kWristMarker]).norm();
  const double model_ab = (im.palm_marker - im.wrist_marker).norm();
  if (!(ab > 0.1 * model_ab)) {
    return fail(StrCat("wrist and palm markers are ", ab * s, " mm apart (the model has ", model_ab * s,
                       " mm): coincident markers, cannot orient the wrist"));
  }
  // A straight middle finger (gestures three, four, open, victory) puts its tip near the
  // extension of the a-b line: with noise it can come within a millimetre of it, where the exact
  // wrist's roll (the middle tip in the middle finger's plane) is undefined. The roll is then
  // taken from the other fingertips (Impl::RollScanWrist); only when every tip is on the line is
  // the roll undefined.
  bool middle_on_axis = false;
  {
    const Eigen::Vector3d u = (m.p[kPalmMarker] - m.p[kWristMarker]) / ab;
    auto off_axis_of = [&](int marker) {
      const Eigen::Vector3d d = m.p[marker] - m.p[kWristMarker];
      return (d - d.dot(u) * u).norm();
    };
    const double off_axis = off_axis_of(kMiddleTip);
    middle_on_axis = !(off_axis > kMinMiddleOffAxisMm);
    if (middle_on_axis) {
      bool other_tip_off_axis = false;
      for (int tip : {kThumbTip, kIndexTip, kRingTip, kLittleTip}) {
        if (m.present[tip] && off_axis_of(tip) > kMinMiddleOffAxisMm) other_tip_off_axis = true;
      }
      if (!other_tip_off_axis) {
        return fail(StrCat("middle fingertip is ", off_axis * s,
                           " mm from the wrist-palm line and no other fingertip is off it: collinear markers, the "
                           "wrist roll is undefined"));
      }
    }
  }

  StepLog log;
  ReducedPose pose;
  std::optional<ReducedPose> before_prior;  // refined's fit before a finger prior
  std::array<bool, kNumFingers> clamped{};
  const bool paper = options.method == FitMethod::kPaper;
  if (options.method == FitMethod::kGeneric) {
    const Clock::time_point t0 = Clock::now();
    ReducedPose start = im.neutral;
    SetWrist(Eigen::Matrix3d::Identity(), im.WristTranslation(m, Eigen::Matrix3d::Identity()), &start);
    log.Add("start", start);
    const LeastSquaresFit ls = CeresLeastSquares(im.model, m.p, m.present, start, options.max_solver_iterations);
    pose = ls.pose;
    result.iterations = ls.iterations;
    result.converged = ls.converged;
    log.Add("solve", pose);
    result.time.refine_us = MicrosSince(t0);
  } else {
    const Clock::time_point t0 = Clock::now();
    std::vector<Eigen::Matrix3d> wrists;
    if (paper) {
      wrists.push_back(im.PaperWrist(m, options.wrist_grid_steps, im.initial, &log));
    } else {
      wrists = middle_on_axis ? std::vector<Eigen::Matrix3d>{im.RollScanWrist(m)} : im.ExactWrist(m);
    }
    result.time.wrist_us = MicrosSince(t0);
    // Exact: up to two wrist candidates; keep the one whose fingers II-V reach their tips best
    // (the thumb decides only when the fingers cannot).
    const Clock::time_point t1 = Clock::now();
    std::vector<LimbFit> fits;
    for (const Eigen::Matrix3d& r : wrists) fits.push_back(im.FitFingers(m, r, im.WristTranslation(m, r), im.initial, !paper));
    result.time.fingers_us = MicrosSince(t1);
    const Clock::time_point t2 = Clock::now();
    if (fits.size() == 2 && std::abs(fits[0].tip_residual_mm - fits[1].tip_residual_mm) < 1.0) {
      for (LimbFit& lf : fits) im.FitThumbPhase(m, !paper, &lf);
    } else {
      if (fits.size() == 2 && fits[1].tip_residual_mm < fits[0].tip_residual_mm) std::swap(fits[0], fits[1]);
      fits.resize(1);
      im.FitThumbPhase(m, !paper, &fits[0]);
    }
    result.time.thumb_us = MicrosSince(t2);
    LimbFit best = std::move(fits[0]);
    if (fits.size() == 2 && fits[1].tip_residual_mm < best.tip_residual_mm) best = std::move(fits[1]);
    if (!paper) {
      ReducedPose wrist_only = im.initial;
      for (int i = 0; i < 6; ++i) wrist_only[i] = best.pose[i];
      log.Add("wrist", wrist_only);
    }
    log.Append(best.log);
    pose = best.pose;
    clamped = best.clamped;
    result.iterations = 1;
    if (options.method == FitMethod::kRefined) {
      const Clock::time_point t3 = Clock::now();
      LeastSquaresFit ls = RefineLeastSquares(im.model, m.p, m.present, pose, options.max_solver_iterations);
      int iterations = ls.iterations;
      // Multi-start (docs/fitter.md): only when the fit leaves an rms marker residual above
      // refine_retry_rms_mm; each alternative gets a short probe and is solved to the end only when
      // the probe comes within kProbeCostRatio of the best cost so far.
      int present_markers = 0;
      for (bool p : m.present) present_markers += p ? 1 : 0;
      const double retry_cost = 0.5 * present_markers * options.refine_retry_rms_mm * options.refine_retry_rms_mm;
      if (options.refine_starts > 1 && ls.final_cost > retry_cost) {
        constexpr int kProbeIterations = 5;
        constexpr double kProbeCostRatio = 1.5;
        for (const ReducedPose& start : im.AlternativeStarts(m, wrists, pose, options.refine_starts - 1)) {
          LeastSquaresFit alt = RefineLeastSquares(im.model, m.p, m.present, start,
                                                   std::min(kProbeIterations, options.max_solver_iterations));
          iterations += alt.iterations;
          if (!alt.converged && alt.final_cost < kProbeCostRatio * ls.final_cost) {
            alt = RefineLeastSquares(im.model, m.p, m.present, alt.pose, options.max_solver_iterations);
            iterations += alt.iterations;
          }
          if (alt.final_cost < ls.final_cost - 1e-9 * (1.0 + ls.final_cost)) ls = alt;
        }
      }
      log.Add("refine", ls.pose);
      if (options.finger_prior.has_value()) {
        before_prior = ls.pose;
        const PriorFit map = FitWithFingerPrior(im.model, m.p, m.present, *options.finger_prior,
                                                options.finger_prior->marker_noise_mm / s, ls,
                                                options.max_solver_iterations);
        iterations += map.iterations;
        ls = map.ls;
        result.prior_used = true;
        result.prior_template = map.component;
        log.Add("prior", ls.pose);
      }
      if (options.pose_prior.has_value()) {
        before_prior = ls.pose;
        const PosePrior& given = *options.pose_prior;
        const auto solve = [&](const ReducedPose& start, const ParameterPrior& prior) {
          RefineTerms terms;
          terms.prior = &prior;
          return RefineLeastSquares(im.model, m.p, m.present, start, options.max_solver_iterations, terms);
        };
        const PosePriorFit map = MapUnderPosePrior(im.model, solve, ToParameterPrior(im.model, given, s),
                                                   given.marker_noise_mm / s, given.gate_chi2, ls);
        iterations += map.iterations;
        result.pose_prior_used = true;
        result.pose_prior_rejected = map.rejected;
        result.pose_prior_chi2 = map.chi2;
        if (!map.rejected) ls = map.ls;
        log.Add("pose_prior", ls.pose);
      }
      pose = ls.pose;
      result.iterations = iterations;
      result.converged = ls.converged;
      result.time.refine_us = MicrosSince(t3);
      clamped = {};
    }
  }

  // Outputs, back in the input frame (x s).
  const HandPose full = ToFull(im.model, pose);
  const HandKinematics kin = ForwardKinematics(im.model, full);
  std::array<Eigen::Vector3d, kNumFingers> fitted_tips;
  for (Finger f : kAllFingers) fitted_tips[FingerIndex(f)] = kin.markers[kTipMarker(f)];
  result.error_rate = ErrorRate(im.model, fitted_tips, m, &result.tip_distance_mm);
  for (Finger f : kAllFingers) result.tip_measured[FingerIndex(f)] = m.present[kTipMarker(f)];
  if (options.record_error_steps) {
    Impl::TipCache cache;
    result.error_rate_per_step.reserve(log.poses.size());
    for (size_t k = 0; k < log.poses.size(); ++k) {
      result.error_rate_per_step.push_back(ErrorRate(im.model, im.TipMarkers(log.poses[k], &cache), m, nullptr));
    }
    result.step_names.assign(log.names.begin(), log.names.end());
  }
  if (options.method == FitMethod::kRefined || options.method == FitMethod::kGeneric) {
    // Clamped: a finger that misses its tip by > 1 mm with a parameter at a joint limit. With a
    // finger prior, judged on the fit before it: the prior moves tips off their markers on purpose,
    // and whether a tip is reachable is the markers' property.
    const ReducedPose& judged = before_prior ? *before_prior : pose;
    std::array<double, kNumFingers> judged_distance = result.tip_distance_mm;
    if (before_prior) ErrorRate(im.model, im.TipMarkers(*before_prior), m, &judged_distance);
    for (Finger f : kAllFingers) {
      const FingerReducedParams fp = ReducedParamsOf(f);
      if (judged_distance[FingerIndex(f)] <= 1.0) continue;
      for (int idx : {fp.abd, fp.flex, fp.pip}) {
        if (idx >= 0 && (judged[idx] <= im.limits[idx].lower + 1e-9 || judged[idx] >= im.limits[idx].upper - 1e-9)) {
          clamped[FingerIndex(f)] = true;
        }
      }
    }
  }
  result.pose = full;
  result.pose[kWristTx] *= s;
  result.pose[kWristTy] *= s;
  result.pose[kWristTz] *= s;
  for (int i = 0; i < kNumMarkers; ++i) result.fitted_markers[i] = kin.markers[i] * s;
  for (int k = 0; k < kNumKeypoints; ++k) result.keypoints[k] = kin.keypoints[k] * s;
  for (double& d : result.tip_distance_mm) d *= s;

  std::vector<std::string> clamped_names;
  for (Finger f : kAllFingers) {
    if (clamped[FingerIndex(f)]) clamped_names.push_back(FingerName(f));
  }
  std::ostringstream msg;
  result.status = FitStatus::kOk;
  if (!missing.empty()) {
    result.status = FitStatus::kPartial;
    msg << "fitted without marker(s)";
    for (const std::string& n : missing) msg << " " << n;
    msg << " (those fingers keep the initial pose)";
  }
  if (!clamped_names.empty()) {
    if (result.status == FitStatus::kOk) result.status = FitStatus::kClamped;
    if (!missing.empty()) msg << "; ";
    msg << "tip outside the reachable region, clamped:";
    for (const std::string& n : clamped_names) msg << " " << n;
  }
  if (middle_on_axis && options.method != FitMethod::kPaper && options.method != FitMethod::kGeneric) {
    if (msg.tellp() > 0) msg << "; ";
    msg << "middle fingertip within " << kMinMiddleOffAxisMm * s
        << " mm of the wrist-palm line: wrist roll from the other fingertips";
  }
  if (result.prior_used) {
    if (msg.tellp() > 0) msg << "; ";
    const FingerPrior& prior = *options.finger_prior;
    const int k = result.prior_template;
    msg << "finger prior: "
        << (k < 0 ? std::string("none of the templates (uniform)")
                  : "template " + (prior.names.empty() ? std::to_string(k) : prior.names[static_cast<size_t>(k)]));
  }
  if (options.pose_prior) AppendPosePriorOutcome(result, options.pose_prior->gate_chi2, &msg);
  if ((options.method == FitMethod::kRefined || options.method == FitMethod::kGeneric) && !result.converged) {
    if (msg.tellp() > 0) msg << "; ";
    msg << "solver stopped at the iteration limit";
  }
  if (!result.pose.AllFinite()) return fail("internal error: non-finite pose");
  result.message = msg.str();
  result.time.total_us = MicrosSince(t_start);
  return result;
}

}  // namespace handfit
