#pragma once
// Phase 1 of Lien & Huang §3.2: the wrist's rotation from the markers. The paper's alignment
// measure (§3.2.1, Eq. 11-13 and Fig. 6: a coarse grid over phi_x, phi_y with phi_z in closed
// form, then the fine adjustment), and beyond the paper an exact closed-form wrist (the a->b
// direction and the middle finger's flexion plane) with a roll scan for a middle tip on the a-b
// line. Internal to handfit_fitter (HandFitter::Fit, fitter/fitter.cc). Rotations are world
// (working frame, fitter/fit_state.h) from the model's wrist frame W; lengths in mm.

#include <array>
#include <vector>

#include <Eigen/Core>

#include "fitter/finger_fit.h"
#include "fitter/fit_state.h"
#include "hand/hand_model.h"
#include "hand/hand_pose.h"

namespace handfit::internal {

// A frame the markers alone define (world from marker frame): x along a->b, z the radial side
// (the component perpendicular to x of a radial minus an ulnar fingertip: thumb - little, else the
// next pair present and at least 5 mm apart across x, else a single tip from a), y = z x x. For a
// hand at the model's wrist orientation it is close to the wrist frame W. It moves with the
// markers: the same markers under any rigid motion give the same frame, moved.
Eigen::Matrix3d WorldFromMarkerFrame(const Measured& m);

class WristSolver {
 public:
  // The alignment measure's constants come from `model` in the pose `initial` (§4.3: fingers II-IV
  // bent), whose wrist is ignored.
  WristSolver(const HandModel& model, const ReducedPose& initial);

  // Paper §3.2.1: coarse grid of grid_steps x (grid_steps / 2 + 1) over (phi_x, phi_y) minimising U
  // (Eq. 13), the angles of the wrist relative to the marker frame (WorldFromMarkerFrame, so the
  // result moves with the markers), then the fine adjustment in halving steps down to 0.1 deg. phi_z (Fig. 6) is solved
  // in closed form for every candidate (phi_x, phi_y), so U is always evaluated with the palm in
  // place (docs/fitter.md). Logs "wrist_coarse" and "wrist_fine_phi_z" with `fingers`' angles.
  Eigen::Matrix3d PaperWrist(const Measured& m, int grid_steps, const ReducedPose& fingers, StepLog* log) const;

  // Exact wrist (beyond the paper): R maps the model a->b direction onto the measured one and
  // puts the measured middle tip in the middle finger's flexion plane. Up to two solutions; none
  // when no roll does.
  std::vector<Eigen::Matrix3d> ExactWrist(const Measured& m) const;

  // The exact wrist when the middle tip is on the a-b line: the a->b direction as in ExactWrist,
  // the roll about it that minimises the marker cost with every finger re-solved by the exact IK
  // (`limbs`, from `initial`): a scan in 10 deg steps, then golden-section search within +-10 deg
  // of the best.
  Eigen::Matrix3d RollScanWrist(const Measured& m, const FingerSolver& limbs, const ReducedPose& initial) const;

  // U of Eq. (13) for the world-from-wrist rotation r (the paper's alignment measure; 0 when every
  // weighted measured tip lies in its finger's flexion plane of the initial model).
  double AlignmentMeasure(const Measured& m, const Eigen::Matrix3d& r) const { return AlignmentU(m, r); }

  // The translation that puts the model's wrist marker a on the measured one under rotation r.
  Eigen::Vector3d WristTranslation(const Measured& m, const Eigen::Matrix3d& r) const;

 private:
  Eigen::Matrix3d AlignedAb(const Measured& m) const;
  // The wrist search's per-fit constants (PrepareWristSearch).
  struct WristSearch {
    Eigen::Vector3d ba;  // measured b - a
    int count = 0;
    std::array<Eigen::Vector3d, 4> d, offset, cross;  // measured tip - a; a_W - joint 1; u1 x u2
    std::array<double, 4> weight{};
  };
  double AlignmentU(const Measured& m, const Eigen::Matrix3d& r) const;
  void PhiZFromRotatedBa(const Eigen::Vector3d& w, Eigen::Vector2d* cs_z) const;
  Eigen::Matrix3d SolvePhiZ(const Measured& m, const Eigen::Matrix3d& rxy, Eigen::Vector2d* cs_z) const;
  WristSearch PrepareWristSearch(const Measured& m) const;
  double SearchU(const WristSearch& ws, double cx, double sx, double cy, double sy, Eigen::Vector2d* cs_z) const;
  double AlignmentAt(const Measured& m, Eigen::Vector3d* phi) const;
  std::vector<Eigen::Vector3d> CoarseGrid(const WristSearch& ws, int grid_steps, int count) const;
  Eigen::Vector3d FineAdjust(const WristSearch& ws, double grid_step, double u, const Eigen::Vector3d& phi,
                             double* u_out) const;
  // The paper wrist's search (docs/fitter.md, "Phase 1: wrist"): the fine adjustment runs from the
  // kFineStarts best grid points, in kFineDirections directions, at most kMaxFinePasses moves per step.
  static constexpr int kFineStarts = 4;
  static constexpr int kFineDirections = 32;
  static constexpr int kMaxFinePasses = 100;

  Eigen::Vector3d wrist_marker_, palm_marker_;  // a, b in W
  // Wrist coarse grid (Eq. 12-13), in W for the initial model.
  std::array<Eigen::Vector3d, kNumFingers> joint1_, cross12_;
  std::array<double, kNumFingers> weight_{};
  // Middle finger flexion plane in W (abduction 0): normal and a point on it.
  Eigen::Vector3d middle_normal_, middle_point_;
  // phi_z (Fig. 6) condition constants: n = index tip x little tip of the initial model (W),
  // n . (b_W - a_W), b_W - a_W.
  Eigen::Vector3d phi_z_normal_, palm_from_wrist_marker_;
  double phi_z_rhs_ = 0.0;
};

}  // namespace handfit::internal
