#include "fitter/refine.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <ceres/ceres.h>

#include "hand/kinematics.h"

namespace handfit {
namespace {

using Vec20 = Eigen::Matrix<double, kNumReduced, 1>;
using Vec21 = Eigen::Matrix<double, kNumResiduals, 1>;
using Mat20 = Eigen::Matrix<double, kNumReduced, kNumReduced>;

// Column of d(point)/d(angle) for a revolute joint: axis x (point - pivot).
inline Eigen::Vector3d RevoluteColumn(const Eigen::Isometry3d& joint_frame, const Eigen::Vector3d& point) {
  return joint_frame.linear().col(2).cross(point - joint_frame.translation());
}

void Residuals(const std::array<Eigen::Vector3d, kNumMarkers>& sites,
               const std::array<Eigen::Vector3d, kNumMarkers>& measured, const std::array<bool, kNumMarkers>& present,
               Vec21* r) {
  for (int i = 0; i < kNumMarkers; ++i) {
    r->segment<3>(3 * i) = present[i] ? Eigen::Vector3d(sites[i] - measured[i]) : Eigen::Vector3d::Zero();
  }
}

void ZeroMissingRows(const std::array<bool, kNumMarkers>& present, MarkerJacobianMatrix* j) {
  for (int i = 0; i < kNumMarkers; ++i) {
    if (!present[i]) j->middleRows<3>(3 * i).setZero();
  }
}

// A diagonal W without rotation terms (the finger prior): e is then pose - mean and the prior's
// normal-equation rows are diagonal, the cheap case.
bool IsDiagonalWithoutRotation(const ReducedMatrix& w) {
  for (int c = 0; c < kNumReduced; ++c) {
    for (int r = 0; r < kNumReduced; ++r) {
      if (r != c && w(r, c) != 0.0) return false;
    }
  }
  return w(kRWristRx, kRWristRx) == 0.0 && w(kRWristRy, kRWristRy) == 0.0 && w(kRWristRz, kRWristRz) == 0.0;
}

// ParameterPrior::Cost with its weight's shape known (`diagonal`: IsDiagonalWithoutRotation), so the
// solver tests the shape once per solve, not once per cost.
double PriorCost(const ParameterPrior& prior, bool diagonal, const ReducedPose& pose) {
  if (diagonal) {
    double cost = 0;
    for (int i = 0; i < kNumReduced; ++i) {
      const double r = prior.weight(i, i) * (pose[i] - prior.mean[i]);
      cost += 0.5 * r * r;
    }
    return cost;
  }
  return 0.5 * (prior.weight * prior.Error(pose)).squaredNorm();
}

// The prior's Gauss-Newton terms in the solver's parameters (rotation as body-frame increments):
// h += (W J)^T (W J), g += (W J)^T W e, with J = de/d(increment).
void AddPriorTerms(const ParameterPrior& prior, bool diagonal, const ReducedPose& pose, Mat20* h, Vec20* g) {
  if (diagonal) {
    for (int i = 0; i < kNumReduced; ++i) {
      const double w2 = prior.weight(i, i) * prior.weight(i, i);
      (*h)(i, i) += w2;
      (*g)[i] += w2 * (pose[i] - prior.mean[i]);
    }
    return;
  }
  const Vec20 e = prior.Error(pose);
  Mat20 de = Mat20::Identity();
  de.block<3, 3>(kRWristRx, kRWristRx) = InverseRightJacobianSo3(e.segment<3>(kRWristRx));
  const Mat20 wj = prior.weight * de;
  *h += wj.transpose() * wj;
  *g += wj.transpose() * (prior.weight * e);
}

}  // namespace

void MarkerSitesAndJacobian(const HandModel& model, const ReducedPose& reduced, RotationParam rotation,
                            std::array<Eigen::Vector3d, kNumMarkers>* sites, MarkerJacobianMatrix* jacobian) {
  const HandPose pose = ToFull(model, reduced);
  const HandKinematics kin = ForwardKinematics(model, pose);
  *sites = kin.markers;
  if (jacobian == nullptr) return;
  MarkerJacobianMatrix& j = *jacobian;
  j.setZero();
  const Eigen::Matrix3d r = kin.WorldFromWrist().linear();
  const Eigen::Vector3d t = kin.WorldFromWrist().translation();
  std::array<Eigen::Vector3d, 3> axes;
  if (rotation == RotationParam::kLocal) {
    axes = {r.col(0), r.col(1), r.col(2)};
  } else {
    const Eigen::Matrix3d rx(Eigen::AngleAxisd(reduced[kRWristRx], Eigen::Vector3d::UnitX()));
    const Eigen::Matrix3d rxy = rx * Eigen::AngleAxisd(reduced[kRWristRy], Eigen::Vector3d::UnitY()).toRotationMatrix();
    axes = {Eigen::Vector3d::UnitX(), rx.col(1), rxy.col(2)};
  }
  for (int m = 0; m < kNumMarkers; ++m) {
    const Eigen::Vector3d& p = kin.markers[m];
    j.block<3, 3>(3 * m, kRWristTx).setIdentity();
    for (int k = 0; k < 3; ++k) j.block<3, 1>(3 * m, kRWristRx + k) = axes[k].cross(p - t);
  }
  const HandConstraints& c = model.constraints();
  // Thumb: theta0 drives rows 0 (x1), 1 (x m) and 2 (x 1/7.5).
  {
    const Finger f = Finger::kThumb;
    const int row = 3 * kThumbTip;
    const Eigen::Vector3d& p = kin.markers[kThumbTip];
    j.block<3, 1>(row, kRThumbCmcRot) = RevoluteColumn(kin.WorldFromFrame(f, 0), p) +
                                        c.thumb_cmc_slope * RevoluteColumn(kin.WorldFromFrame(f, 1), p) +
                                        c.thumb_mcp_abd_from_cmc_rot * RevoluteColumn(kin.WorldFromFrame(f, 2), p);
    j.block<3, 1>(row, kRThumbMcpFlex) = RevoluteColumn(kin.WorldFromFrame(f, 3), p);
    j.block<3, 1>(row, kRThumbIp) = RevoluteColumn(kin.WorldFromFrame(f, 4), p);
  }
  for (const Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle}) {
    const FingerReducedParams fc = ReducedParamsOf(f);
    const int m = kThumbTip + FingerIndex(f);
    const Eigen::Vector3d& p = kin.markers[m];
    if (fc.abd >= 0) j.block<3, 1>(3 * m, fc.abd) = RevoluteColumn(kin.WorldFromFrame(f, 1), p);
    j.block<3, 1>(3 * m, fc.flex) = RevoluteColumn(kin.WorldFromFrame(f, 2), p);
    j.block<3, 1>(3 * m, fc.pip) = RevoluteColumn(kin.WorldFromFrame(f, 3), p) +
                                   c.dip_from_pip * RevoluteColumn(kin.WorldFromFrame(f, 4), p);
  }
}

LeastSquaresFit BoundedLevenbergMarquardt(const HandModel& model, const MarkerResidualFunction& evaluate,
                                          const ReducedPose& start, int max_iterations, const ParameterPrior* prior) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  LeastSquaresFit out;
  out.pose = start;
  MarkerJacobianMatrix jac;
  Vec21 res;
  evaluate(out.pose, &res, &jac);
  const bool diagonal_prior = prior != nullptr && IsDiagonalWithoutRotation(prior->weight);
  const auto prior_cost = [prior, diagonal_prior](const ReducedPose& p) {
    return prior != nullptr ? PriorCost(*prior, diagonal_prior, p) : 0.0;
  };
  double cost = 0.5 * res.squaredNorm() + prior_cost(out.pose);
  double lambda = 1e-4;
  Eigen::Matrix3d rot = RotationFromEulerXyz({out.pose[kRWristRx], out.pose[kRWristRy], out.pose[kRWristRz]});
  bool need_jacobian = false;
  for (int it = 0; it < max_iterations; ++it) {
    if (need_jacobian) {  // the residuals are the accepted candidate's
      Vec21 same_res;
      evaluate(out.pose, &same_res, &jac);
      need_jacobian = false;
    }
    out.iterations = it + 1;
    Mat20 h = jac.transpose() * jac;
    Vec20 g = jac.transpose() * res;
    if (prior != nullptr) AddPriorTerms(*prior, diagonal_prior, out.pose, &h, &g);
    // Active set: a parameter at a bound whose descent direction points outwards, or nowhere (a
    // gradient that is zero to rounding), stays fixed. The tolerance makes the choice the same for
    // the same markers in any frame: a zero gradient's sign is rounding, and a free parameter with a
    // zero gradient would be moved off its bound by the coupling alone, on a different path.
    const double zero_gradient = 1e-12 * (1.0 + g.norm());
    std::array<bool, kNumReduced> active{};
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      active[i] = (out.pose[i] <= limits[i].lower + 1e-12 && g[i] > -zero_gradient) ||
                  (out.pose[i] >= limits[i].upper - 1e-12 && g[i] < zero_gradient);
      if (active[i]) g[i] = 0.0;
    }
    // Euclidean norms: unlike the max norm they do not depend on the frame's axes.
    if (g.norm() < 1e-9) {
      out.converged = true;
      break;
    }
    Mat20 damped = h;
    damped.diagonal() += lambda * (h.diagonal() + Vec20::Constant(1e-6));
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      if (!active[i]) continue;
      damped.row(i).setZero();
      damped.col(i).setZero();
      damped(i, i) = 1.0;
    }
    const Vec20 delta = -damped.ldlt().solve(g);
    // Candidate: translation and fingers additive (projected on the limits), rotation on SO(3).
    ReducedPose cand = out.pose;
    for (int i = kRWristTx; i <= kRWristTz; ++i) cand[i] += delta[i];
    const Eigen::Vector3d drot = delta.segment<3>(kRWristRx);
    Eigen::Matrix3d cand_rot = rot;
    if (drot.norm() > 0) cand_rot = rot * Eigen::AngleAxisd(drot.norm(), drot.normalized()).toRotationMatrix();
    const Eigen::Vector3d phi = EulerXyzFromRotation(cand_rot);
    cand[kRWristRx] = phi.x();
    cand[kRWristRy] = phi.y();
    cand[kRWristRz] = phi.z();
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      cand[i] = std::clamp(cand[i] + delta[i], limits[i].lower, limits[i].upper);
    }
    Vec21 cand_res;
    evaluate(cand, &cand_res, nullptr);
    const double cand_cost = 0.5 * cand_res.squaredNorm() + prior_cost(cand);
    if (cand_cost < cost) {
      const double decrease = cost - cand_cost;
      out.pose = cand;
      rot = cand_rot;
      res = cand_res;
      cost = cand_cost;
      need_jacobian = true;
      lambda = std::max(lambda * 0.2, 1e-10);
      if (decrease < 1e-10 * (1.0 + cost) || delta.norm() < 1e-10) {
        out.converged = true;
        break;
      }
    } else {
      lambda *= 10.0;
      if (lambda > 1e10) {
        out.converged = true;  // no descent direction left: a (constrained) minimum
        break;
      }
    }
  }
  out.final_cost = cost;
  return out;
}

Eigen::Matrix3d InverseRightJacobianSo3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  Eigen::Matrix3d hat;
  hat << 0, -phi.z(), phi.y(), phi.z(), 0, -phi.x(), -phi.y(), phi.x(), 0;
  // 1/theta^2 - (1 + cos theta) / (2 theta sin theta), which tends to 1/12 (series below 1e-4).
  const double c = theta < 1e-4 ? 1.0 / 12.0 + theta * theta / 720.0
                                : 1.0 / (theta * theta) - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Eigen::Matrix3d::Identity() + 0.5 * hat + c * hat * hat;
}

ReducedVector ReducedDifference(const ReducedPose& from, const ReducedPose& pose) {
  ReducedVector e;
  for (int i = 0; i < kNumReduced; ++i) e[i] = pose[i] - from[i];
  const Eigen::Matrix3d r_from = RotationFromEulerXyz({from[kRWristRx], from[kRWristRy], from[kRWristRz]});
  const Eigen::Matrix3d r = RotationFromEulerXyz({pose[kRWristRx], pose[kRWristRy], pose[kRWristRz]});
  const Eigen::AngleAxisd relative(r_from.transpose() * r);
  e.segment<3>(kRWristRx) = relative.angle() * relative.axis();
  return e;
}

double ParameterPrior::Cost(const ReducedPose& pose) const {
  return PriorCost(*this, IsDiagonalWithoutRotation(weight), pose);
}

LeastSquaresFit RefineLeastSquares(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                                   const std::array<bool, kNumMarkers>& present, const ReducedPose& start,
                                   int max_iterations, const RefineTerms& terms) {
  const auto evaluate = [&](const ReducedPose& pose, Vec21* residuals, MarkerJacobianMatrix* jacobian) {
    std::array<Eigen::Vector3d, kNumMarkers> sites;
    MarkerSitesAndJacobian(model, pose, RotationParam::kLocal, &sites, jacobian);
    if (jacobian != nullptr) {
      ZeroMissingRows(present, jacobian);
      for (int i = 0; i < kNumReduced; ++i) {
        if (terms.frozen[static_cast<size_t>(i)]) jacobian->col(i).setZero();
      }
    }
    Residuals(sites, measured, present, residuals);
  };
  if (terms.prior == nullptr) return BoundedLevenbergMarquardt(model, evaluate, start, max_iterations);
  ParameterPrior prior = *terms.prior;  // a frozen parameter has no prior term either
  for (int i = 0; i < kNumReduced; ++i) {
    if (terms.frozen[static_cast<size_t>(i)]) prior.weight.col(i).setZero();
  }
  return BoundedLevenbergMarquardt(model, evaluate, start, max_iterations, &prior);
}

namespace {

class MarkerCost final : public ceres::SizedCostFunction<kNumResiduals, kNumReduced> {
 public:
  MarkerCost(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
             const std::array<bool, kNumMarkers>& present)
      : model_(model), measured_(measured), present_(present) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    ReducedPose pose;
    for (int i = 0; i < kNumReduced; ++i) pose[i] = parameters[0][i];
    std::array<Eigen::Vector3d, kNumMarkers> sites;
    MarkerJacobianMatrix jac;
    const bool want_jacobian = jacobians != nullptr && jacobians[0] != nullptr;
    MarkerSitesAndJacobian(model_, pose, RotationParam::kEuler, &sites, want_jacobian ? &jac : nullptr);
    Vec21 res;
    Residuals(sites, measured_, present_, &res);
    Eigen::Map<Vec21> residual_map(residuals);
    residual_map = res;
    if (want_jacobian) {
      ZeroMissingRows(present_, &jac);
      Eigen::Map<Eigen::Matrix<double, kNumResiduals, kNumReduced, Eigen::RowMajor>> jacobian_map(jacobians[0]);
      jacobian_map = jac;
    }
    return true;
  }

 private:
  const HandModel& model_;
  const std::array<Eigen::Vector3d, kNumMarkers>& measured_;
  const std::array<bool, kNumMarkers>& present_;
};

}  // namespace

LeastSquaresFit CeresLeastSquares(const HandModel& model, const std::array<Eigen::Vector3d, kNumMarkers>& measured,
                                  const std::array<bool, kNumMarkers>& present, const ReducedPose& start,
                                  int max_iterations) {
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  std::array<double, kNumReduced> x = start.p;
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  problem.AddResidualBlock(new MarkerCost(model, measured, present), nullptr, x.data());
  for (int i = kRWristRx; i < kNumReduced; ++i) {
    x[i] = std::clamp(x[i], limits[i].lower, limits[i].upper);
    problem.SetParameterLowerBound(x.data(), i, limits[i].lower);
    problem.SetParameterUpperBound(x.data(), i, limits[i].upper);
  }
  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = max_iterations;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  LeastSquaresFit out;
  for (int i = 0; i < kNumReduced; ++i) out.pose[i] = x[i];
  out.iterations = static_cast<int>(summary.iterations.size());
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.final_cost = summary.final_cost;
  return out;
}

}  // namespace handfit
