#include "fitter/solution_functions.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Dense>

#include "core/check.h"
#include "core/units.h"
#include "hand/kinematics.h"

namespace handfit {
namespace {

constexpr int kNumRegionBins = 40;

struct Sample {
  double t2_deg, t3_deg, r_mm, eta_deg;
};

std::array<double, 3> FlexAngles(const HandModel& model, Finger f, double t2_rad, double t3_rad) {
  if (f == Finger::kThumb) return {t2_rad, t3_rad, 0.0};
  return {t2_rad, t3_rad, model.constraints().dip_from_pip * t3_rad};
}

// Flexion ranges used for the grid (the §4.2 ranges, which are the model's flexion limits).
JointLimit Theta2Limit(const HandModel& model, Finger f) {
  return model.limit(f == Finger::kThumb ? kThumbMcpFlex : FirstDof(f) + 1);
}
JointLimit Theta3Limit(const HandModel& model, Finger f) {
  return model.limit(f == Finger::kThumb ? kThumbIp : FirstDof(f) + 2);
}

std::vector<Sample> GridSamples(const HandModel& model, Finger f, double step_deg) {
  const JointLimit l2 = Theta2Limit(model, f), l3 = Theta3Limit(model, f);
  const int n2 = static_cast<int>(std::lround(RadToDeg(l2.upper - l2.lower) / step_deg));
  const int n3 = static_cast<int>(std::lround(RadToDeg(l3.upper - l3.lower) / step_deg));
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

// Roots of a x^2 + b x + c = 0 (numerically stable); picks the root inside [lo, hi], or the
// one nearest to it; for no real root, the vertex (closest approach).
double SolveQuadraticInRange(double a, double b, double c, double lo, double hi) {
  auto distance = [lo, hi](double x) { return x < lo ? lo - x : (x > hi ? x - hi : 0.0); };
  const double scale = std::max({std::abs(a), std::abs(b), 1e-300});
  if (std::abs(a) < 1e-12 * scale || std::abs(a) * (hi - lo) < 1e-12 * std::abs(b)) {
    return std::abs(b) > 0 ? -c / b : 0.5 * (lo + hi);
  }
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return -b / (2 * a);
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  const double x1 = q / a;
  const double x2 = q != 0 ? c / q : x1;
  return distance(x1) <= distance(x2) ? x1 : x2;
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
    sf.theta2_max_deg = RadToDeg(Theta2Limit(model, f).upper);
    sf.theta3_max_deg = RadToDeg(Theta3Limit(model, f).upper);
  }
  out.fitted_scale_ = model.scale().uniform;
  return out;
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
                context << ": '" << key << "' must be an array of " << N << " numbers");
  std::array<double, N> a{};
  for (size_t i = 0; i < N; ++i) {
    HANDFIT_CHECK(obj[key][i].is_number(), context << ": '" << key << "'[" << i << "] is not a number");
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
    };
  }
  return {{"format", "handfit.solution_functions/1"},
          {"description",
           "Lien & Huang (1998) solution functions Eq. (7)-(10) and reachable region (Fig. 12), least squares on "
           "a (theta2, theta3) grid over the Sec. 4.2 ranges; generated by `handfit solution-functions`."},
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
  }
  return out;
}

}  // namespace handfit
