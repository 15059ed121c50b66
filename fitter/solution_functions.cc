#include "fitter/solution_functions.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <vector>

#include <Eigen/Dense>

#include "core/check.h"
#include "core/units.h"
#include "hand/kinematics.h"

namespace handfit {

JointLimit Theta2Limit(const HandModel& model, Finger f) {
  return model.limit(f == Finger::kThumb ? kThumbMcpFlex : FirstDof(f) + 1);
}
JointLimit Theta3Limit(const HandModel& model, Finger f) {
  return model.limit(f == Finger::kThumb ? kThumbIp : FirstDof(f) + 2);
}

namespace {

constexpr int kNumRegionBins = 40;
// Exponent of the angle-error norm the coefficients are refined for (0: plain least squares).
constexpr int kAngleLpExponent = 128;

struct Sample {
  double t2_deg, t3_deg, r_mm, eta_deg;
};

std::array<double, 3> FlexAngles(const HandModel& model, Finger f, double t2_rad, double t3_rad) {
  if (f == Finger::kThumb) return {t2_rad, t3_rad, 0.0};
  return {t2_rad, t3_rad, model.constraints().dip_from_pip * t3_rad};
}

constexpr double kMaxGridPoints = 4e6;  // ~1 GB while fitting

std::vector<Sample> GridSamples(const HandModel& model, Finger f, double step_deg) {
  const JointLimit l2 = Theta2Limit(model, f), l3 = Theta3Limit(model, f);
  const double n2_real = std::round(RadToDeg(l2.upper - l2.lower) / step_deg);
  const double n3_real = std::round(RadToDeg(l3.upper - l3.lower) / step_deg);
  // The fit holds about 250 bytes per grid point (the sample, three design rows, the QR's copy).
  HANDFIT_CHECK((n2_real + 1) * (n3_real + 1) <= kMaxGridPoints,
                "solution functions: a grid step of " << step_deg << " deg makes " << (n2_real + 1) * (n3_real + 1)
                                                      << " grid points for the " << FingerName(f)
                                                      << " finger, over the budget of " << kMaxGridPoints
                                                      << " (about 250 bytes each); use a step of at least 0.1 deg");
  const int n2 = static_cast<int>(n2_real);
  const int n3 = static_cast<int>(n3_real);
  std::vector<Sample> samples;
  samples.reserve(static_cast<size_t>((n2 + 1) * (n3 + 1)));
  for (int i = 0; i <= n2; ++i) {
    for (int j = 0; j <= n3; ++j) {
      const double t2 = l2.lower + (l2.upper - l2.lower) * i / n2;
      const double t3 = l3.lower + (l3.upper - l3.lower) * j / n3;
      const Eigen::Vector3d tip = TipMarkerInMpFrame(model, f, FlexAngles(model, f, t2, t3));
      const REta re = REtaFromTip(tip.x(), tip.y());
      samples.push_back({RadToDeg(t2), RadToDeg(t3), re.r_mm, re.eta_deg});
    }
  }
  return samples;
}

// Least squares for the coefficients of the basis rows (QR, well conditioned at this size).
template <int N>
std::array<double, N> LeastSquares(const Eigen::MatrixXd& design, const Eigen::VectorXd& target) {
  const Eigen::VectorXd x = design.colPivHouseholderQr().solve(target);
  std::array<double, N> out{};
  for (int i = 0; i < N; ++i) out[i] = x[i];
  return out;
}

double Poly2(const std::array<double, 3>& c, double r) { return c[0] + c[1] * r + c[2] * r * r; }

// How SolveQuadraticInRange found its answer (for the derivative of the answer).
enum class RootKind { kRoot, kVertex, kDegenerate };

// Roots of a x^2 + b x + c = 0 (numerically stable); picks the root inside [lo, hi], or the
// one nearest to it; for no real root, the vertex (closest approach).
double SolveQuadraticInRange(double a, double b, double c, double lo, double hi, RootKind* kind = nullptr) {
  auto distance = [lo, hi](double x) { return x < lo ? lo - x : (x > hi ? x - hi : 0.0); };
  RootKind dummy;
  RootKind& k = kind != nullptr ? *kind : dummy;
  k = RootKind::kRoot;
  const double scale = std::max({std::abs(a), std::abs(b), 1e-300});
  if (std::abs(a) < 1e-12 * scale || std::abs(a) * (hi - lo) < 1e-12 * std::abs(b)) {
    if (std::abs(b) > 0) return -c / b;
    k = RootKind::kDegenerate;
    return 0.5 * (lo + hi);
  }
  const double disc = b * b - 4 * a * c;
  if (disc < 0) {
    k = RootKind::kVertex;
    return -b / (2 * a);
  }
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  const double x1 = q / a;
  const double x2 = q != 0 ? c / q : x1;
  return distance(x1) <= distance(x2) ? x1 : x2;
}

// The answer x of SolveQuadraticInRange clamped to [lo, hi], and its derivative with respect
// to (a, b, c): implicit differentiation of a x^2 + b x + c = 0 at a root, of x = -b / 2a at
// the vertex; zero where the clamp is active.
double ClampedRootAndGradient(double a, double b, double c, double lo, double hi, Eigen::Vector3d* grad) {
  RootKind kind;
  const double x = SolveQuadraticInRange(a, b, c, lo, hi, &kind);
  const double xc = std::clamp(x, lo, hi);
  grad->setZero();
  if (xc != x) return xc;
  if (kind == RootKind::kVertex) {
    *grad << b / (2 * a * a), -1 / (2 * a), 0.0;
  } else if (kind == RootKind::kRoot) {
    const double slope = 2 * a * x + b;
    if (std::abs(slope) > 1e-12) *grad << -x * x / slope, -x / slope, -1 / slope;
  }
  return xc;
}

// Minimax-on-angles refinement of the coefficients (see SolutionFunctions::Fit). Fits
// `params` (N of them) to minimise sum_i (e_i / s)^p over the samples, where e_i is a
// recovered angle's error (deg) returned by `error(params, sample, &gradient)`, by
// Levenberg-Marquardt on the residuals (e_i / s)^(p/2), p raised in steps (continuation) and
// s = the current max |e_i| at each step. Deterministic: fixed steps and iteration counts,
// serial sums in sample order.
constexpr std::array<int, 6> kLpExponents = {4, 8, 16, 32, 64, 128};
constexpr int kLpIterationsPerExponent = 8;

double IntPow(double x, int n) {
  double r = 1.0;
  for (int i = 0; i < n; ++i) r *= x;
  return r;
}

template <int N, class ErrorFn>
Eigen::Matrix<double, N, 1> MinimiseAngleErrorLp(Eigen::Matrix<double, N, 1> params, const std::vector<Sample>& samples,
                                                 int exponent, const ErrorFn& error) {
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  Vec grad;
  auto max_error = [&](const Vec& x) {
    double m = 0.0;
    for (const Sample& s : samples) m = std::max(m, std::abs(error(x, s, &grad)));
    return m;
  };
  for (int p : kLpExponents) {
    if (p > exponent) break;
    const double scale = std::max(max_error(params), 1e-9);
    const int half = p / 2;
    auto cost = [&](const Vec& x) {
      double c = 0.0;
      for (const Sample& s : samples) c += IntPow(std::abs(error(x, s, &grad)) / scale, p);
      return c;
    };
    double current = cost(params);
    double lambda = 1e-3;
    for (int it = 0; it < kLpIterationsPerExponent; ++it) {
      Mat jtj = Mat::Zero();
      Vec jtg = Vec::Zero();
      for (const Sample& s : samples) {
        const double e = error(params, s, &grad) / scale;
        const double ae = std::abs(e);
        const double pw = IntPow(ae, half - 1);  // g = |e|^(p/2), dg/de = (p/2) |e|^(p/2-1) sign(e)
        const double g = pw * ae;
        const Vec jg = (half * pw * (e >= 0 ? 1.0 : -1.0) / scale) * grad;
        jtj.noalias() += jg * jg.transpose();
        jtg.noalias() += jg * g;
      }
      bool accepted = false;
      for (int attempt = 0; attempt < 12 && !accepted; ++attempt) {
        Mat damped = jtj;
        damped.diagonal() += lambda * jtj.diagonal();
        const Vec step = -damped.ldlt().solve(jtg);
        const double next = step.allFinite() ? cost(params + step) : current;
        if (next < current) {
          params += step;
          current = next;
          lambda = std::max(lambda / 3, 1e-9);
          accepted = true;
        } else {
          lambda *= 4;
        }
      }
      if (!accepted) break;
    }
  }
  return params;
}

std::array<double, 3> Lengths(const HandModel& model, Finger f) { return model.MarkerChainLengthsMm(f); }

// Planar tip for flexions (t2 = 0, t3) and d(r^2)/dt3.
void RSquared(const std::array<double, 3>& len, double kappa, double t3, double* r2, double* dr2) {
  const double c3 = std::cos(t3), s3 = std::sin(t3);
  const double ck = std::cos(kappa * t3), sk = std::sin(kappa * t3);
  const double cd = std::cos((kappa - 1) * t3), sd = std::sin((kappa - 1) * t3);
  *r2 = len[0] * len[0] + len[1] * len[1] + len[2] * len[2] + 2 * len[0] * len[1] * c3 + 2 * len[0] * len[2] * ck +
        2 * len[1] * len[2] * cd;
  *dr2 = -2 * len[0] * len[1] * s3 - 2 * len[0] * len[2] * kappa * sk - 2 * len[1] * len[2] * (kappa - 1) * sd;
}

// theta3 from Eq. (8) for the r of a sample, as in Solve (with the gradient with respect to
// A, B, C), and theta2 from Eq. (10) (with the gradient with respect to Eq. (9)'s a..f).
double Theta3FromR(const Eigen::Vector3d& abc, double r_mm, double theta3_max_deg, Eigen::Vector3d* grad) {
  return ClampedRootAndGradient(abc[0], abc[1], abc[2] - r_mm, 0.0, theta3_max_deg, grad);
}
double Theta2FromREta(const Eigen::Matrix<double, 6, 1>& q, double r_mm, double eta_deg, double theta2_max_deg,
                      Eigen::Matrix<double, 6, 1>* grad) {
  Eigen::Vector3d g;
  const double t2 = ClampedRootAndGradient(q[0], q[1] * r_mm + q[3], q[2] * r_mm * r_mm + q[4] * r_mm + q[5] - eta_deg,
                                           0.0, theta2_max_deg, &g);
  *grad << g[0], g[1] * r_mm, g[2] * r_mm * r_mm, g[1], g[2] * r_mm, g[2];
  return t2;
}

// Starting from the least-squares coefficients, re-chooses them for what Eq. (19) measures:
// the errors of the recovered angles over the grid, in the max sense (an L_p norm with p =
// kAngleLpExponent, approaching the minimax fit). theta3 depends on Eq. (8)'s A, B, C only and
// theta2 on Eq. (9)'s a..f only, so the two are separate problems (3 and 6 parameters). The
// line theta2 = m theta3 + k and Eq. (7)'s a, b, d stay the least-squares ones; c, e, f of
// Eq. (7) absorb the new A, B, C so that Eq. (7) -> (8) still holds exactly.
// r depends on theta3 only, so the theta3 problem runs on one grid row (theta2 = its first
// value: the same objective up to a constant factor, and n2 + 1 times cheaper).
void RefineForAngleErrors(const std::vector<Sample>& samples, FingerSolutionFunction* sf) {
  const double t3_max = sf->theta3_max_deg, t2_max = sf->theta2_max_deg;
  std::vector<Sample> row;
  for (const Sample& s : samples) {
    if (s.t2_deg == samples.front().t2_deg) row.push_back(s);
  }
  const Eigen::Vector3d abc = MinimiseAngleErrorLp<3>(
      Eigen::Vector3d(sf->r_quadratic[0], sf->r_quadratic[1], sf->r_quadratic[2]), row, kAngleLpExponent,
      [t3_max](const Eigen::Vector3d& x, const Sample& s, Eigen::Vector3d* grad) {
        return Theta3FromR(x, s.r_mm, t3_max, grad) - s.t3_deg;
      });
  const Eigen::Matrix<double, 6, 1> q = MinimiseAngleErrorLp<6>(
      Eigen::Map<const Eigen::Matrix<double, 6, 1>>(sf->eta_coeffs.data()), samples, kAngleLpExponent,
      [t2_max](const Eigen::Matrix<double, 6, 1>& x, const Sample& s, Eigen::Matrix<double, 6, 1>* grad) {
        return Theta2FromREta(x, s.r_mm, s.eta_deg, t2_max, grad) - s.t2_deg;
      });
  for (int i = 0; i < 6; ++i) sf->eta_coeffs[static_cast<size_t>(i)] = q[i];
  sf->r_quadratic = {abc[0], abc[1], abc[2]};
  auto& [a, b, c, d, e, f] = sf->r_coeffs;
  const double m = sf->line_m, k = sf->line_k;
  c = abc[0] - a * m * m - b * m;
  e = abc[1] - 2 * a * m * k - b * k - d * m;
  f = abc[2] - a * k * k - d * k;
}

}  // namespace

REta REtaFromTip(double x_mm, double y_mm) { return {std::hypot(x_mm, y_mm), RadToDeg(std::atan2(y_mm, x_mm))}; }

SolutionFunctions SolutionFunctions::Fit(const HandModel& model, double grid_step_deg) {
  HANDFIT_CHECK(std::isfinite(grid_step_deg) && grid_step_deg > 0 && grid_step_deg <= 10,
                "solution functions: grid step " << grid_step_deg << " deg outside (0, 10]");
  SolutionFunctions out;
  out.fitted_scale_ = 1.0;
  out.grid_step_deg_ = grid_step_deg;
  for (Finger f : kAllFingers) {
    FingerSolutionFunction& sf = out.fingers_[FingerIndex(f)];
    sf.theta2_max_deg = RadToDeg(Theta2Limit(model, f).upper);
    sf.theta3_max_deg = RadToDeg(Theta3Limit(model, f).upper);
    sf.theta2_min_deg = RadToDeg(Theta2Limit(model, f).lower);
    sf.theta3_min_deg = RadToDeg(Theta3Limit(model, f).lower);
    sf.chain_lengths_mm = Lengths(model, f);
    sf.dip_from_pip = f == Finger::kThumb ? 0.0 : model.constraints().dip_from_pip;
    const std::vector<Sample> samples = GridSamples(model, f, grid_step_deg);
    const auto n = static_cast<Eigen::Index>(samples.size());
    Eigen::MatrixXd design(n, 6), line(n, 2), eta_design(n, 6);
    Eigen::VectorXd r(n), eta(n), t2(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const Sample& s = samples[static_cast<size_t>(i)];
      design.row(i) << s.t2_deg * s.t2_deg, s.t2_deg * s.t3_deg, s.t3_deg * s.t3_deg, s.t2_deg, s.t3_deg, 1.0;
      line.row(i) << s.t3_deg, 1.0;
      eta_design.row(i) << s.t2_deg * s.t2_deg, s.t2_deg * s.r_mm, s.r_mm * s.r_mm, s.t2_deg, s.r_mm, 1.0;
      r[i] = s.r_mm;
      eta[i] = s.eta_deg;
      t2[i] = s.t2_deg;
    }
    sf.r_coeffs = LeastSquares<6>(design, r);
    const std::array<double, 2> mk = LeastSquares<2>(line, t2);
    sf.line_m = mk[0];
    sf.line_k = mk[1];
    const auto& [a, b, c, d, e, ff] = sf.r_coeffs;
    const double m = sf.line_m, k = sf.line_k;
    sf.r_quadratic = {a * m * m + b * m + c, 2 * a * m * k + b * k + d * m + e, a * k * k + d * k + ff};
    sf.eta_coeffs = LeastSquares<6>(eta_design, eta);
    if (kAngleLpExponent > 0) RefineForAngleErrors(samples, &sf);
    sf.fit_rms_r_mm = std::sqrt((design * Eigen::Map<const Eigen::Matrix<double, 6, 1>>(sf.r_coeffs.data()) - r)
                                    .squaredNorm() / static_cast<double>(n));
    sf.fit_rms_eta_deg =
        std::sqrt((eta_design * Eigen::Map<const Eigen::Matrix<double, 6, 1>>(sf.eta_coeffs.data()) - eta)
                      .squaredNorm() / static_cast<double>(n));
    // Reachable region (Fig. 12): extremes of eta per r bin, then quadratics in r.
    sf.r_min_mm = r.minCoeff();
    sf.r_max_mm = r.maxCoeff();
    std::vector<double> lo_eta(kNumRegionBins, 1e300), hi_eta(kNumRegionBins, -1e300);
    std::vector<double> lo_r(kNumRegionBins), hi_r(kNumRegionBins);
    const double bin_width = (sf.r_max_mm - sf.r_min_mm) / kNumRegionBins;
    for (const Sample& s : samples) {
      const int bin = std::clamp(static_cast<int>((s.r_mm - sf.r_min_mm) / bin_width), 0, kNumRegionBins - 1);
      if (s.eta_deg < lo_eta[bin]) {
        lo_eta[bin] = s.eta_deg;
        lo_r[bin] = s.r_mm;
      }
      if (s.eta_deg > hi_eta[bin]) {
        hi_eta[bin] = s.eta_deg;
        hi_r[bin] = s.r_mm;
      }
    }
    std::vector<int> filled;
    for (int bin = 0; bin < kNumRegionBins; ++bin) {
      if (hi_eta[bin] >= lo_eta[bin]) filled.push_back(bin);
    }
    const auto nb = static_cast<Eigen::Index>(filled.size());
    Eigen::MatrixXd lo_design(nb, 3), hi_design(nb, 3);
    Eigen::VectorXd lo_target(nb), hi_target(nb);
    for (Eigen::Index i = 0; i < nb; ++i) {
      const int bin = filled[static_cast<size_t>(i)];
      lo_design.row(i) << 1.0, lo_r[bin], lo_r[bin] * lo_r[bin];
      hi_design.row(i) << 1.0, hi_r[bin], hi_r[bin] * hi_r[bin];
      lo_target[i] = lo_eta[bin];
      hi_target[i] = hi_eta[bin];
    }
    sf.eta_lower = LeastSquares<3>(lo_design, lo_target);
    sf.eta_upper = LeastSquares<3>(hi_design, hi_target);
    // Shift both bounds outwards until every grid sample lies inside: the region contains all
    // reachable targets, so only truly unreachable ones are clamped.
    double lo_shift = 0.0, hi_shift = 0.0;
    for (const Sample& s : samples) {
      lo_shift = std::max(lo_shift, Poly2(sf.eta_lower, s.r_mm) - s.eta_deg);
      hi_shift = std::max(hi_shift, s.eta_deg - Poly2(sf.eta_upper, s.r_mm));
    }
    sf.eta_lower[0] -= lo_shift;
    sf.eta_upper[0] += hi_shift;
  }
  out.fitted_scale_ = model.scale().uniform;
  return out;
}

bool SolutionFunctions::FitsModel(const HandModel& model, double grid_step_deg) const {
  constexpr double kRelTol = 1e-12, kTolDeg = 1e-9;
  if (std::abs(grid_step_deg_ - grid_step_deg) > 1e-12 || !(fitted_scale_ > 0)) return false;
  const double ratio = model.scale().uniform / fitted_scale_;
  for (Finger f : kAllFingers) {
    const FingerSolutionFunction& sf = finger(f);
    const std::array<double, 3> len = Lengths(model, f);
    for (size_t i = 0; i < 3; ++i) {
      if (!(std::abs(len[i] - ratio * sf.chain_lengths_mm[i]) <= kRelTol * len[i])) return false;
    }
    const JointLimit l2 = Theta2Limit(model, f), l3 = Theta3Limit(model, f);
    if (!(std::abs(RadToDeg(l2.lower) - sf.theta2_min_deg) <= kTolDeg &&
          std::abs(RadToDeg(l2.upper) - sf.theta2_max_deg) <= kTolDeg &&
          std::abs(RadToDeg(l3.lower) - sf.theta3_min_deg) <= kTolDeg &&
          std::abs(RadToDeg(l3.upper) - sf.theta3_max_deg) <= kTolDeg)) {
      return false;
    }
    const double dip = f == Finger::kThumb ? 0.0 : model.constraints().dip_from_pip;
    if (!(std::abs(dip - sf.dip_from_pip) <= 1e-12)) return false;
  }
  return true;
}

std::string DefaultSolutionFunctionsPath() { return std::string(HANDFIT_ASSETS_DIR) + "/solution_functions.json"; }

SolutionFunctions SolutionFunctions::ForModel(const HandModel& model) {
  const std::string path = DefaultSolutionFunctionsPath();
  std::ifstream in(path);
  if (in) {
    try {
      SolutionFunctions shipped = FromJson(Json::parse(in), path);
      if (shipped.FitsModel(model)) return shipped;
    } catch (const std::exception&) {
      // A missing, stale or malformed asset: fit instead (same numbers, slower).
    }
  }
  return Fit(model);
}

PlanarIkResult SolutionFunctions::Solve(Finger f, double r_mm, double eta_deg, double scale) const {
  const FingerSolutionFunction& sf = finger(f);
  PlanarIkResult result;
  constexpr double kTolMm = 1e-6, kTolDeg = 1e-6;
  const double r_in = r_mm / scale;
  const double r = std::clamp(std::isfinite(r_in) ? r_in : sf.r_max_mm, sf.r_min_mm, sf.r_max_mm);
  if (!(std::abs(r - r_in) <= kTolMm)) result.clamped = true;
  double lower = Poly2(sf.eta_lower, r), upper = Poly2(sf.eta_upper, r);
  if (lower > upper) lower = upper = 0.5 * (lower + upper);
  const double eta = std::clamp(std::isfinite(eta_deg) ? eta_deg : lower, lower, upper);
  if (!(std::abs(eta - eta_deg) <= kTolDeg)) result.clamped = true;
  const auto& [qa, qb, qc] = sf.r_quadratic;
  const double t3 = std::clamp(SolveQuadraticInRange(qa, qb, qc - r, 0.0, sf.theta3_max_deg), 0.0, sf.theta3_max_deg);
  const auto& [a, b, c, d, e, ff] = sf.eta_coeffs;
  const double l = a, m = b * r + d, n = c * r * r + e * r + ff;
  const double t2 = std::clamp(SolveQuadraticInRange(l, m, n - eta, 0.0, sf.theta2_max_deg), 0.0, sf.theta2_max_deg);
  result.theta2_rad = DegToRad(t2);
  result.theta3_rad = DegToRad(t3);
  return result;
}

PlanarIkResult ExactPlanarIk(const HandModel& model, Finger f, double x_mm, double y_mm) {
  constexpr double kClampTolMm = 1e-6;
  constexpr double kClampTolRad = 1e-9;
  const std::array<double, 3> len = Lengths(model, f);
  const JointLimit l2 = Theta2Limit(model, f), l3 = Theta3Limit(model, f);
  const double kappa = f == Finger::kThumb ? 1.0 : 1.0 + model.constraints().dip_from_pip;
  PlanarIkResult result;
  const double target = std::hypot(x_mm, y_mm);
  const double target2 = target * target;
  double r2_lo, r2_hi, dummy;
  RSquared(len, kappa, l3.lower, &r2_lo, &dummy);  // r at the smallest theta3: the longest reach
  RSquared(len, kappa, l3.upper, &r2_hi, &dummy);
  const double r_long = std::sqrt(r2_lo), r_short = std::sqrt(r2_hi);
  double t3;
  if (!(target < r_long)) {
    t3 = l3.lower;
    result.clamped = target > r_long + kClampTolMm;
  } else if (target <= r_short) {
    t3 = l3.upper;
    result.clamped = target < r_short - kClampTolMm;
  } else if (f == Finger::kThumb) {
    const double cos_t3 = (target2 - len[0] * len[0] - len[1] * len[1]) / (2 * len[0] * len[1]);
    t3 = std::clamp(std::acos(std::clamp(cos_t3, -1.0, 1.0)), l3.lower, l3.upper);
  } else {
    // Safeguarded Newton on r^2(t3) - target^2, decreasing in t3 on the range. Start from the
    // two-link estimate that lumps the middle and distal phalanges together.
    double lo = l3.lower, hi = l3.upper;
    const double l2sum = len[1] + len[2];
    const double cos_guess = (target2 - len[0] * len[0] - l2sum * l2sum) / (2 * len[0] * l2sum);
    t3 = std::clamp(std::acos(std::clamp(cos_guess, -1.0, 1.0)) / (0.5 * (1 + kappa)), lo, hi);
    for (int it = 0; it < 60; ++it) {
      double r2, dr2;
      RSquared(len, kappa, t3, &r2, &dr2);
      const double g = r2 - target2;
      if (g > 0) lo = t3; else hi = t3;
      double next = dr2 != 0 ? t3 - g / dr2 : 0.5 * (lo + hi);
      if (!(next >= lo && next <= hi)) next = 0.5 * (lo + hi);
      const double step = std::abs(next - t3);
      t3 = next;
      if (step <= 1e-15 * (1.0 + t3) || hi - lo <= 1e-15) break;
      if (step < 1e-9) {
        // Quadratic convergence: one more Newton step reaches machine precision.
        RSquared(len, kappa, t3, &r2, &dr2);
        if (dr2 != 0) t3 = std::clamp(t3 - (r2 - target2) / dr2, l3.lower, l3.upper);
        break;
      }
    }
  }
  const Eigen::Vector3d tip0 = TipMarkerInMpFrame(model, f, FlexAngles(model, f, 0.0, t3));
  const double beta = std::atan2(tip0.y(), tip0.x());
  double t2 = std::remainder(std::atan2(y_mm, x_mm) - beta, 2 * kPi);
  // Out of range: the nearer end on the circle.
  if (t2 < l2.lower - kClampTolRad || t2 > l2.upper + kClampTolRad) {
    result.clamped = true;
    const double to_lo = std::abs(std::remainder(t2 - l2.lower, 2 * kPi));
    const double to_hi = std::abs(std::remainder(t2 - l2.upper, 2 * kPi));
    t2 = to_lo <= to_hi ? l2.lower : l2.upper;
  }
  result.theta2_rad = std::clamp(t2, l2.lower, l2.upper);
  result.theta3_rad = t3;
  return result;
}

RegressionAccuracy EvaluateRegressionIk(const HandModel& model, const SolutionFunctions& functions, double step_deg) {
  HANDFIT_CHECK(std::isfinite(step_deg) && step_deg > 0 && step_deg <= 10,
                "regression accuracy: step " << step_deg << " deg outside (0, 10]");
  RegressionAccuracy acc;
  double sum = 0.0;
  long count = 0;
  for (Finger f : kAllFingers) {
    const std::vector<Sample> samples = GridSamples(model, f, step_deg);
    double fsum = 0.0, fmax = 0.0;
    for (const Sample& s : samples) {
      const PlanarIkResult ik = functions.Solve(f, s.r_mm, s.eta_deg, model.scale().uniform / functions.fitted_scale());
      const double e2 = std::abs(RadToDeg(ik.theta2_rad) - s.t2_deg);
      const double e3 = std::abs(RadToDeg(ik.theta3_rad) - s.t3_deg);
      fsum += e2 + e3;
      fmax = std::max({fmax, e2, e3});
    }
    const int i = FingerIndex(f);
    acc.finger_mean_deg[i] = fsum / (2.0 * static_cast<double>(samples.size()));
    acc.finger_max_deg[i] = fmax;
    acc.max_abs_error_deg = std::max(acc.max_abs_error_deg, fmax);
    sum += fsum;
    count += 2 * static_cast<long>(samples.size());
  }
  acc.mean_abs_error_deg = sum / static_cast<double>(count);
  return acc;
}

namespace {

template <size_t N>
Json ArrayToJson(const std::array<double, N>& a) {
  Json j = Json::array();
  for (double v : a) j.push_back(v);
  return j;
}

template <size_t N>
std::array<double, N> ArrayFromJson(const Json& obj, const std::string& key, const std::string& context) {
  HANDFIT_CHECK(obj.contains(key) && obj[key].is_array() && obj[key].size() == N,
                context << ": " << Quoted(key) << " must be an array of " << N << " numbers");
  std::array<double, N> a{};
  for (size_t i = 0; i < N; ++i) {
    HANDFIT_CHECK(obj[key][i].is_number(), context << ": " << Quoted(key) << "[" << i << "] is not a number");
    a[i] = obj[key][i].get<double>();
  }
  return a;
}

}  // namespace

Json SolutionFunctions::ToJson() const {
  Json fingers = Json::object();
  for (Finger f : kAllFingers) {
    const FingerSolutionFunction& sf = finger(f);
    fingers[FingerName(f)] = {
        {"eq7_r_coeffs_abcdef", ArrayToJson(sf.r_coeffs)},
        {"eq7_line_mk", {sf.line_m, sf.line_k}},
        {"eq8_r_quadratic_ABC", ArrayToJson(sf.r_quadratic)},
        {"eq9_eta_coeffs_abcdef", ArrayToJson(sf.eta_coeffs)},
        {"region_eta_lower_c0c1c2", ArrayToJson(sf.eta_lower)},
        {"region_eta_upper_c0c1c2", ArrayToJson(sf.eta_upper)},
        {"region_r_range_mm", {sf.r_min_mm, sf.r_max_mm}},
        {"theta2_max_deg", sf.theta2_max_deg},
        {"theta3_max_deg", sf.theta3_max_deg},
        {"fit_rms_r_mm", sf.fit_rms_r_mm},
        {"fit_rms_eta_deg", sf.fit_rms_eta_deg},
        {"fitted_for",
         {{"marker_chain_lengths_mm", ArrayToJson(sf.chain_lengths_mm)},
          {"theta2_range_deg", {sf.theta2_min_deg, sf.theta2_max_deg}},
          {"theta3_range_deg", {sf.theta3_min_deg, sf.theta3_max_deg}},
          {"theta4_per_theta3", sf.dip_from_pip}}},
    };
  }
  return {{"format", "handfit.solution_functions/1"},
          {"description",
           "Lien & Huang (1998) solution functions Eq. (7)-(10) and reachable region (Fig. 12) on a (theta2, "
           "theta3) grid over the Sec. 4.2 ranges: least squares on r and eta, then refined to minimise the L_p "
           "norm (p = 128, near minimax) of the recovered angles' errors (docs/fitter.md); generated by `handfit "
           "solution-functions`."},
          {"coefficient_fit", {{"method", "angle_error_lp"}, {"exponent", kAngleLpExponent}}},
          {"units", {{"r", "mm"}, {"angles", "deg"}}},
          {"grid_step_deg", grid_step_deg_},
          {"hand_scale", fitted_scale_},
          {"fingers", fingers}};
}

SolutionFunctions SolutionFunctions::FromJson(const Json& json, const std::string& context) {
  HANDFIT_CHECK(json.is_object() && json.value("format", "") == "handfit.solution_functions/1",
                context << ": not a handfit.solution_functions/1 object");
  SolutionFunctions out;
  out.grid_step_deg_ = RequireNumber(json, "grid_step_deg", context);
  out.fitted_scale_ = RequireNumber(json, "hand_scale", context);
  HANDFIT_CHECK(json.contains("fingers") && json["fingers"].is_object(), context << ": missing 'fingers'");
  for (Finger f : kAllFingers) {
    const std::string fc = context + ": " + FingerName(f);
    HANDFIT_CHECK(json["fingers"].contains(FingerName(f)), context << ": missing finger '" << FingerName(f) << "'");
    const Json& j = json["fingers"][FingerName(f)];
    FingerSolutionFunction& sf = out.fingers_[FingerIndex(f)];
    sf.r_coeffs = ArrayFromJson<6>(j, "eq7_r_coeffs_abcdef", fc);
    const std::array<double, 2> mk = ArrayFromJson<2>(j, "eq7_line_mk", fc);
    sf.line_m = mk[0];
    sf.line_k = mk[1];
    sf.r_quadratic = ArrayFromJson<3>(j, "eq8_r_quadratic_ABC", fc);
    sf.eta_coeffs = ArrayFromJson<6>(j, "eq9_eta_coeffs_abcdef", fc);
    sf.eta_lower = ArrayFromJson<3>(j, "region_eta_lower_c0c1c2", fc);
    sf.eta_upper = ArrayFromJson<3>(j, "region_eta_upper_c0c1c2", fc);
    const std::array<double, 2> rr = ArrayFromJson<2>(j, "region_r_range_mm", fc);
    sf.r_min_mm = rr[0];
    sf.r_max_mm = rr[1];
    sf.theta2_max_deg = RequireNumber(j, "theta2_max_deg", fc);
    sf.theta3_max_deg = RequireNumber(j, "theta3_max_deg", fc);
    sf.fit_rms_r_mm = RequireNumber(j, "fit_rms_r_mm", fc);
    sf.fit_rms_eta_deg = RequireNumber(j, "fit_rms_eta_deg", fc);
    // Optional (older files lack it): without it FitsModel is false, so ForModel re-fits.
    if (j.contains("fitted_for")) {
      const Json& ff = j["fitted_for"];
      sf.chain_lengths_mm = ArrayFromJson<3>(ff, "marker_chain_lengths_mm", fc + ": fitted_for");
      sf.theta2_min_deg = ArrayFromJson<2>(ff, "theta2_range_deg", fc + ": fitted_for")[0];
      sf.theta3_min_deg = ArrayFromJson<2>(ff, "theta3_range_deg", fc + ": fitted_for")[0];
      sf.dip_from_pip = RequireNumber(ff, "theta4_per_theta3", fc + ": fitted_for");
    }
  }
  return out;
}

}  // namespace handfit
