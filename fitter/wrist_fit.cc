// The wrist phase (Lien & Huang §3.2.1) and the exact wrist beyond it; docs/fitter.md explains
// each step.

#include "fitter/wrist_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include <Eigen/Geometry>

#include "core/units.h"
#include "hand/kinematics.h"

namespace handfit::internal {

void SetWrist(const Eigen::Matrix3d& world_from_wrist_rot, const Eigen::Vector3d& t, ReducedPose* pose) {
  const Eigen::Vector3d phi = EulerXyzFromRotation(world_from_wrist_rot);
  (*pose)[kRWristTx] = t.x();
  (*pose)[kRWristTy] = t.y();
  (*pose)[kRWristTz] = t.z();
  (*pose)[kRWristRx] = phi.x();
  (*pose)[kRWristRy] = phi.y();
  (*pose)[kRWristRz] = phi.z();
}

Eigen::Matrix3d WristRotationOf(const ReducedPose& pose) {
  return RotationFromEulerXyz({pose[kRWristRx], pose[kRWristRy], pose[kRWristRz]});
}

Eigen::Vector3d WristTranslationOf(const ReducedPose& pose) {
  return Eigen::Vector3d(pose[kRWristTx], pose[kRWristTy], pose[kRWristTz]);
}

namespace {

// R = Rx(phi_x) Ry(phi_y) Rz(phi_z) (Eq. 11) from the cosines and sines, written out: the
// wrist search evaluates it often.
Eigen::Matrix3d EulerMatrixCs(double cx, double sx, double cy, double sy, double cz, double sz) {
  Eigen::Matrix3d r;
  r << cy * cz, -cy * sz, sy,                                    //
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

// A rotation taking unit vector `from` onto unit vector `to`.
Eigen::Matrix3d RotationBetween(const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
  return Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix();
}

// Below this spread (mm, perpendicular to a->b) a pair of fingertips does not set the marker
// frame's radial axis; the next pair does.
constexpr double kMinRadialSpreadMm = 5.0;

// The markers moved into the marker frame: p' = world_from_markers^T (p - a).
Measured InMarkerFrame(const Measured& m, const Eigen::Matrix3d& world_from_markers) {
  Measured out = m;
  for (int i = 0; i < kNumMarkers; ++i) {
    if (m.present[i]) out.p[i] = world_from_markers.transpose() * (m.p[i] - m.p[kWristMarker]);
  }
  return out;
}

}  // namespace

Eigen::Matrix3d WorldFromMarkerFrame(const Measured& m) {
  const Eigen::Vector3d x = (m.p[kPalmMarker] - m.p[kWristMarker]).normalized();
  const auto perpendicular = [&](const Eigen::Vector3d& d) -> Eigen::Vector3d { return d - d.dot(x) * x; };
  // Radial minus ulnar fingertips, the widest-spread pairs first; then single tips from a.
  constexpr std::array<std::array<int, 2>, 6> kPairs = {{{kThumbTip, kLittleTip},
                                                         {kIndexTip, kLittleTip},
                                                         {kThumbTip, kRingTip},
                                                         {kIndexTip, kRingTip},
                                                         {kThumbTip, kMiddleTip},
                                                         {kMiddleTip, kLittleTip}}};
  std::optional<Eigen::Vector3d> z;
  for (const auto& [radial, ulnar] : kPairs) {
    if (!m.present[radial] || !m.present[ulnar]) continue;
    const Eigen::Vector3d d = perpendicular(m.p[radial] - m.p[ulnar]);
    if (d.norm() > kMinRadialSpreadMm) {
      z = d.normalized();
      break;
    }
  }
  for (int tip = kThumbTip; !z && tip <= kLittleTip; ++tip) {
    if (!m.present[tip]) continue;
    const Eigen::Vector3d d = perpendicular(m.p[tip] - m.p[kWristMarker]);
    if (d.norm() > kMinRadialSpreadMm) z = d.normalized();
  }
  if (!z) {  // every tip on the a-b line: no direction the markers define; any perpendicular
    z = perpendicular(std::abs(x.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()).normalized();
  }
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(2) = *z;
  r.col(1) = z->cross(x);
  return r;
}

WristSolver::WristSolver(const HandModel& model, const ReducedPose& initial) {
  wrist_marker_ = model.WristMarkerInWrist();
  palm_marker_ = model.PalmMarkerInWrist();
  ReducedPose at_origin = initial;
  for (int i = 0; i < 6; ++i) at_origin[i] = 0.0;
  const HandKinematics kin = ForwardKinematics(model, ToFull(model, at_origin));
  weight_ = {0.0, 0.25, 1.0, 0.25, 0.25};  // middle finger weighted most (Eq. 13)
  for (Finger f : kFingersIIToV) {
    const int i = FingerIndex(f);
    joint1_[i] = kin.WorldFromFrame(f, 0).translation();
    const Eigen::Vector3d u1 = (kin.markers[TipMarkerOf(f)] - joint1_[i]).normalized();
    const Eigen::Vector3d u2 = (kin.WorldFromFrame(f, 1).translation() - joint1_[i]).normalized();
    cross12_[i] = u1.cross(u2);  // the little finger is straight: ~0, so it drops out as in the paper
  }
  const DhRow& meta = model.Rows(Finger::kMiddle)[0];
  const DhRow& abd = model.Rows(Finger::kMiddle)[1];
  const Eigen::Isometry3d mp = model.WristFromBase(Finger::kMiddle) * DhTransform(meta, meta.theta_offset_rad) *
                               DhTransform(abd, abd.theta_offset_rad);
  middle_normal_ = mp.linear().col(2);
  middle_point_ = mp.translation();
  phi_z_normal_ = kin.markers[TipMarkerOf(Finger::kIndex)].cross(kin.markers[TipMarkerOf(Finger::kLittle)]);
  palm_from_wrist_marker_ = palm_marker_ - wrist_marker_;
  phi_z_rhs_ = phi_z_normal_.dot(palm_from_wrist_marker_);
}

Eigen::Vector3d WristSolver::WristTranslation(const Measured& m, const Eigen::Matrix3d& r) const {
  return m.p[kWristMarker] - r * wrist_marker_;
}

// ---- the paper's alignment measure ----------------------------------------------------------

// U of Eq. (13) for world_from_wrist rotation `r` (translation from marker a).
double WristSolver::AlignmentU(const Measured& m, const Eigen::Matrix3d& r) const {
  double u = 0.0;
  for (Finger f : kFingersIIToV) {
    const int i = FingerIndex(f);
    if (!m.present[TipMarkerOf(f)] || weight_[i] == 0.0) continue;
    // Measured tip in W: r^T (tip - a) + a_in_W; u3 from the model's joint 1 to it (Eq. 12).
    const Eigen::Vector3d v3 = r.transpose() * (m.p[TipMarkerOf(f)] - m.p[kWristMarker]) + wrist_marker_ - joint1_[i];
    const double n = v3.norm();
    if (n > 1e-9) u += weight_[i] * std::abs(cross12_[i].dot(v3)) / n;
  }
  return u;
}

// (cos, sin) of phi_z for w = (Rx Ry)^T (b - a): Rz(-z) w = (c wx + s wy, -s wx + c wy, wz), and
// n . (Rz(-z) w + a_W) = n . b_W; of the two roots, the one pointing Rz(-z) w nearest to b_W - a_W.
// Leaves *cs_z unchanged when there is no root.
void WristSolver::PhiZFromRotatedBa(const Eigen::Vector3d& w, Eigen::Vector2d* cs_z) const {
  const Eigen::Vector3d& n = phi_z_normal_;
  const double a = n.x() * w.x() + n.y() * w.y();
  const double b = n.x() * w.y() - n.y() * w.x();
  const double c = phi_z_rhs_ - n.z() * w.z();
  std::array<Eigen::Vector2d, 2> roots;
  const int count = SolveCosSinPairs(a, b, c, &roots);
  const Eigen::Vector3d& target = palm_from_wrist_marker_;
  double best_dot = -1e300;
  for (int k = 0; k < count; ++k) {
    const double cr = roots[k].x(), sn = roots[k].y();
    const double dot =
        (cr * w.x() + sn * w.y()) * target.x() + (-sn * w.x() + cr * w.y()) * target.y() + w.z() * target.z();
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
Eigen::Matrix3d WristSolver::SolvePhiZ(const Measured& m, const Eigen::Matrix3d& rxy, Eigen::Vector2d* cs_z) const {
  PhiZFromRotatedBa(rxy.transpose() * (m.p[kPalmMarker] - m.p[kWristMarker]), cs_z);
  Eigen::Matrix3d rz;
  rz << cs_z->x(), -cs_z->y(), 0, cs_z->y(), cs_z->x(), 0, 0, 0, 1;
  return rxy * rz;
}

// SolvePhiZ + AlignmentU for R = Rx Ry Rz(phi_z) without forming R (the search evaluates U ~180
// times per fit): the per-fit constants.
WristSolver::WristSearch WristSolver::PrepareWristSearch(const Measured& m) const {
  WristSearch ws;
  ws.ba = m.p[kPalmMarker] - m.p[kWristMarker];
  for (Finger f : kFingersIIToV) {
    const int i = FingerIndex(f);
    if (!m.present[TipMarkerOf(f)] || weight_[i] == 0.0) continue;
    ws.d[ws.count] = m.p[TipMarkerOf(f)] - m.p[kWristMarker];
    ws.offset[ws.count] = wrist_marker_ - joint1_[i];
    ws.cross[ws.count] = cross12_[i];
    ws.weight[ws.count] = weight_[i];
    ++ws.count;
  }
  return ws;
}

// U (Eq. 13) at Rx Ry given by cos/sin, phi_z solved as in SolvePhiZ; (cos, sin) of phi_z out.
double WristSolver::SearchU(const WristSearch& ws, double cx, double sx, double cy, double sy,
                            Eigen::Vector2d* cs_z) const {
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
double WristSolver::AlignmentAt(const Measured& m, Eigen::Vector3d* phi) const {
  Eigen::Vector2d cs;
  const Eigen::Matrix3d r = SolvePhiZ(m, EulerMatrix({phi->x(), phi->y(), 0.0}), &cs);
  phi->z() = std::atan2(cs.y(), cs.x());
  return AlignmentU(m, r);
}

// The `count` grid points (phi_x, phi_y, 0) of least U, least first: phi_x in [-pi, pi) in
// grid_steps steps, phi_y in [-pi/2, pi/2] in grid_steps / 2 + 1 samples.
std::vector<Eigen::Vector3d> WristSolver::CoarseGrid(const WristSearch& ws, int grid_steps, int count) const {
  const int nx = grid_steps, ny = grid_steps / 2 + 1;
  std::vector<std::pair<double, Eigen::Vector3d>> points;
  points.reserve(static_cast<size_t>(nx) * static_cast<size_t>(ny));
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
      points.emplace_back(SearchU(ws, cx, sx, cy.x(), cy.y(), &cs),
                          Eigen::Vector3d(px, -kPi / 2 + kPi * iy / (ny - 1), 0.0));
    }
  }
  const size_t kept = std::min(points.size(), static_cast<size_t>(std::max(count, 1)));
  // Ties keep the grid's order (stable), so the choice does not depend on rounding of the sort.
  std::stable_sort(points.begin(), points.end(), [](const auto& l, const auto& r) { return l.first < r.first; });
  std::vector<Eigen::Vector3d> best;
  for (size_t k = 0; k < kept; ++k) best.push_back(points[k].second);
  return best;
}

// The fine adjustment from `phi` (where U = u): rotate by small deviations while U decreases, in
// halving steps from half the grid step down to 0.1 deg. The deviations are kFineDirections
// directions evenly spread in the (phi_x, phi_y) plane, not only the two axes: U is a sum of
// absolute values, so its valleys are kinks, and a search along the axes alone stops on a kink
// whose descent runs between them (noise-free fist, y, thumbs_up: 7 deg from the truth, where U = 0).
// *u_out: U at the result.
Eigen::Vector3d WristSolver::FineAdjust(const WristSearch& ws, double grid_step, double u,
                                        const Eigen::Vector3d& phi_start, double* u_out) const {
  static const std::array<Eigen::Vector2d, kFineDirections> kDirections = [] {
    std::array<Eigen::Vector2d, kFineDirections> d;
    for (int k = 0; k < kFineDirections; ++k) {
      d[static_cast<size_t>(k)] = {std::cos(2 * kPi * k / kFineDirections), std::sin(2 * kPi * k / kFineDirections)};
    }
    return d;
  }();
  Eigen::Vector3d phi = phi_start;
  Eigen::Vector2d cs_z_best(std::cos(phi.z()), std::sin(phi.z()));
  bool moved = false;
  for (double step = 0.5 * grid_step; step > DegToRad(0.1); step *= 0.5) {
    bool improved = true;
    for (int pass = 0; pass < kMaxFinePasses && improved; ++pass) {
      improved = false;
      for (const Eigen::Vector2d& dir : kDirections) {
        const double ax = phi.x() + step * dir.x(), ay = phi.y() + step * dir.y();
        Eigen::Vector2d cs_z;
        const double cu = SearchU(ws, std::cos(ax), std::sin(ax), std::cos(ay), std::sin(ay), &cs_z);
        if (cu < u) {
          u = cu;
          phi.x() = ax;
          phi.y() = ay;
          cs_z_best = cs_z;
          moved = true;
          improved = true;
          break;
        }
      }
    }
  }
  if (moved) phi.z() = std::atan2(cs_z_best.y(), cs_z_best.x());
  *u_out = u;
  return phi;
}

Eigen::Matrix3d WristSolver::PaperWrist(const Measured& m, int grid_steps, const ReducedPose& fingers,
                                        StepLog* log) const {
  // The search runs in the marker frame, so its grid samples the same orientations relative to
  // the markers whatever the camera; phi are the angles of markers_from_wrist (Eq. 11).
  const Eigen::Matrix3d world_from_markers = WorldFromMarkerFrame(m);
  const Measured in_markers = InMarkerFrame(m, world_from_markers);
  const WristSearch ws = PrepareWristSearch(in_markers);
  const std::vector<Eigen::Vector3d> starts = CoarseGrid(ws, grid_steps, kFineStarts);
  Eigen::Vector3d phi = starts.front();
  AlignmentAt(in_markers, &phi);
  ReducedPose snapshot = fingers;
  auto record = [&](const char* name) {
    const Eigen::Matrix3d r = world_from_markers * EulerMatrix(phi);
    SetWrist(r, WristTranslation(m, r), &snapshot);
    if (log != nullptr) log->Add(name, snapshot);
  };
  record("wrist_coarse");
  // The fine adjustment from each of the best grid points; the least U wins (the first on a tie).
  double best_u = std::numeric_limits<double>::infinity();
  Eigen::Vector3d best_phi = phi;
  for (Eigen::Vector3d start : starts) {
    const double u = AlignmentAt(in_markers, &start);
    double u_end = u;
    const Eigen::Vector3d end = FineAdjust(ws, 2 * kPi / grid_steps, u, start, &u_end);
    if (u_end < best_u) {
      best_u = u_end;
      best_phi = end;
    }
  }
  phi = best_phi;
  record("wrist_fine_phi_z");
  return world_from_markers * EulerMatrix(phi);
}

// The rotation mapping the model's a->b direction onto the measured one, built through the marker
// frame so that it, and every roll measured from it, moves with the markers.
Eigen::Matrix3d WristSolver::AlignedAb(const Measured& m) const {
  return WorldFromMarkerFrame(m) *
         RotationBetween((palm_marker_ - wrist_marker_).normalized(), Eigen::Vector3d::UnitX());
}

// ---- the exact wrist ----------------------------------------------------------------------

std::vector<Eigen::Matrix3d> WristSolver::ExactWrist(const Measured& m) const {
  const Eigen::Vector3d u_m = (m.p[kPalmMarker] - m.p[kWristMarker]).normalized();
  const Eigen::Matrix3d r0 = AlignedAb(m);
  const Eigen::Vector3d v = r0 * middle_normal_;
  const Eigen::Vector3d d = m.p[kMiddleTip] - m.p[kWristMarker];
  // (Rot(u_m, psi) v) . d + n . (a_W - mp_point) = 0.
  const double vu = v.dot(u_m);
  const Eigen::Vector3d v_perp = v - vu * u_m;
  const double a = v_perp.dot(d), b = u_m.cross(v).dot(d);
  const double c = -middle_normal_.dot(wrist_marker_ - middle_point_) - vu * u_m.dot(d);
  int count = 0;
  const std::array<double, 2> psi = SolveCosSin(a, b, c, &count);
  std::vector<Eigen::Matrix3d> out;
  out.reserve(static_cast<size_t>(count));
  for (int k = 0; k < count; ++k) out.push_back(AxisRotation(u_m, psi[k]) * r0);
  return out;
}

Eigen::Matrix3d WristSolver::RollScanWrist(const Measured& m, const FingerSolver& limbs,
                                           const ReducedPose& initial) const {
  const Eigen::Vector3d u_m = (m.p[kPalmMarker] - m.p[kWristMarker]).normalized();
  const Eigen::Matrix3d r0 = AlignedAb(m);
  auto cost_at = [&](double psi) {
    const Eigen::Matrix3d r = AxisRotation(u_m, psi) * r0;
    LimbFit lf = limbs.FitFingers(m, r, WristTranslation(m, r), initial, true);
    limbs.FitThumbPhase(m, true, &lf);
    return limbs.MarkerCost(m, lf.pose);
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

}  // namespace handfit::internal
