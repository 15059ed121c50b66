#include "fitter/calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <span>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "core/check.h"
#include "core/units.h"
#include "fitter/calibration_costs.h"
#include "fitter/fitter.h"
#include "fitter/shape_kinematics.h"
#include "hand/hand_shape_sampler.h"
#include "hand/kinematics.h"

namespace handfit {
namespace {

// ---------------------------------------------------------------------------------------------
// The calibrated dimensions, grouped in parameter blocks: one per finger and one for the palm sites.

// ShapeVector indices (hand/hand_shape.h): phalanges 0-14, CMC 15-29, MP 30-38, yaw 39, palm size
// 40-41, site a 42-44, site b 45-47, tip offset 48.
constexpr int kCmc = 15, kMcp = 30, kYaw = 39, kSiteA = 42, kSiteB = 45;
// The MP coordinates of each finger in the shape vector (index: x z; middle: x; ring, little: x y z).
constexpr int kMcpIndex = kMcp, kMcpMiddle = kMcp + 2, kMcpRing = kMcp + 3, kMcpLittle = kMcp + 6;

struct ShapeBlock {
  std::vector<int> dims;  // ShapeVector indices, in block order
};

// Thumb: phalanges, CMC xyz, yaw. II-V: phalanges, CMC xyz, MP coordinates. Palm: a.y a.z, b xyz.
std::array<ShapeBlock, kNumFingers + 1> MakeBlocks() {
  std::array<ShapeBlock, kNumFingers + 1> b;
  const std::array<std::vector<int>, kNumFingers> mcp = {std::vector<int>{},
                                                         {kMcpIndex, kMcpIndex + 1},
                                                         {kMcpMiddle},
                                                         {kMcpRing, kMcpRing + 1, kMcpRing + 2},
                                                         {kMcpLittle, kMcpLittle + 1, kMcpLittle + 2}};
  for (int f = 0; f < kNumFingers; ++f) {
    for (int j = 0; j < 3; ++j) b[f].dims.push_back(3 * f + j);
    for (int a = 0; a < 3; ++a) b[f].dims.push_back(kCmc + 3 * f + a);
    if (f == 0) b[f].dims.push_back(kYaw);
    for (int d : mcp[f]) b[f].dims.push_back(d);
  }
  b[kNumFingers].dims = {kSiteA + 1, kSiteA + 2, kSiteB, kSiteB + 1, kSiteB + 2};
  return b;
}
const std::array<ShapeBlock, kNumFingers + 1>& Blocks() {
  static const std::array<ShapeBlock, kNumFingers + 1> blocks = MakeBlocks();
  return blocks;
}
constexpr int kPalmBlock = kNumFingers;
using calibration_internal::kFrameBlockSize;

using calibration_internal::JointLimitCost;
// A frame of the hand held flat: its flexion angles, q / s, each N(0, s).
constexpr std::array<int, 10> kFlexionParams = {kRThumbMcpFlex,  kRThumbIp,   kRIndexMcpFlex, kRIndexPip,
                                                kRMiddleMcpFlex, kRMiddlePip, kRRingMcpFlex,  kRRingPip,
                                                kRLittleMcpFlex, kRLittlePip};
class FlatHandCost final : public ceres::SizedCostFunction<kFlexionParams.size(), kFrameBlockSize> {
 public:
  explicit FlatHandCost(double sd_rad) : inv_sd_(1.0 / sd_rad) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    constexpr int kN = kFlexionParams.size();
    for (int i = 0; i < kN; ++i) residuals[i] = inv_sd_ * parameters[0][kFlexionParams[i]];
    if (jacobians != nullptr && jacobians[0] != nullptr) {
      std::fill(jacobians[0], jacobians[0] + kN * kFrameBlockSize, 0.0);
      for (int i = 0; i < kN; ++i) jacobians[0][i * kFrameBlockSize + kFlexionParams[i]] = inv_sd_;
    }
    return true;
  }

 private:
  double inv_sd_;
};

// A limit crossed by 0.5 deg costs as much as a marker off by one noise sd (stiffer limits fit the
// sampled hands less well, docs/hands.md); the penalty's corner is rounded over 0.02 deg either side
// of the limit (JointLimitCost).
constexpr double kLimitScaleRad = 0.5 * kPi / 180.0;
constexpr double kLimitRoundingRad = 0.02 * kPi / 180.0;

// The prior on every calibrated dimension at once: L (theta - mu), L^T L = Sigma^-1.
class ShapePriorCost final : public ceres::CostFunction {
 public:
  ShapePriorCost(Eigen::MatrixXd sqrt_information, Eigen::VectorXd mean)
      : l_(std::move(sqrt_information)), mean_(std::move(mean)) {
    set_num_residuals(static_cast<int>(mean_.size()));
    for (const ShapeBlock& b : Blocks()) mutable_parameter_block_sizes()->push_back(static_cast<int>(b.dims.size()));
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int n = static_cast<int>(mean_.size());
    Eigen::VectorXd theta(n);
    int k = 0;
    for (size_t b = 0; b < Blocks().size(); ++b) {
      for (size_t j = 0; j < Blocks()[b].dims.size(); ++j) theta[k++] = parameters[b][j];
    }
    Eigen::Map<Eigen::VectorXd>(residuals, n) = l_ * (theta - mean_);
    if (jacobians == nullptr) return true;
    int col = 0;
    for (size_t b = 0; b < Blocks().size(); ++b) {
      const int width = static_cast<int>(Blocks()[b].dims.size());
      if (jacobians[b] != nullptr) {
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(jacobians[b], n, width) =
            l_.middleCols(col, width);
      }
      col += width;
    }
    return true;
  }

 private:
  Eigen::MatrixXd l_;
  Eigen::VectorXd mean_;
};

// Stops the solver when the best cost found has improved by less than `tolerance` over the last
// `window` accepted steps and the current iterate is within `tolerance` of it. The cost is half the
// chi-square (every residual in units of its sd), so an absolute tolerance means the same for any
// stated marker noise: a cost change of 1e-4 is a move of about sqrt(2e-4) = 0.014 posterior sds.
// Ceres' function tolerance is relative to the cost, which with noise-free markers is a few units
// (the prior's share) instead of hundreds; and where frames at a joint limit circle the minimum
// with non-monotonic steps, the steps stay far above its step tolerance (docs/hands.md, "Solver").
class CostStallCallback final : public ceres::IterationCallback {
 public:
  CostStallCallback(double tolerance, int window) : tolerance_(tolerance), window_(window) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (!summary.step_is_successful) return ceres::SOLVER_CONTINUE;
    best_.push_back(best_.empty() ? summary.cost : std::min(best_.back(), summary.cost));
    const size_t n = best_.size(), window = static_cast<size_t>(window_);
    if (n > window && best_[n - 1 - window] - best_.back() < tolerance_ && summary.cost - best_.back() < tolerance_) {
      stopped_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool stopped() const { return stopped_; }

 private:
  double tolerance_;
  int window_;
  std::vector<double> best_;  // the lowest cost so far after each accepted step, the start first
  bool stopped_ = false;
};
constexpr double kCostStallTolerance = 1e-4;
constexpr int kCostStallWindow = 5;

// What one solve of the calibration problem ended with.
struct SolveStage {
  int iterations = 0;
  bool converged = false;
  bool at_iteration_limit = false;
  std::string message;
};

SolveStage Solve(ceres::Solver::Options solver, int max_iterations, ceres::Problem* problem) {
  solver.max_num_iterations = max_iterations;
  CostStallCallback stall(kCostStallTolerance, kCostStallWindow);
  solver.callbacks.push_back(&stall);
  ceres::Solver::Summary summary;
  ceres::Solve(solver, problem, &summary);
  HANDFIT_CHECK(std::isfinite(summary.final_cost),
                "calibration: the solver diverged (cost " << summary.final_cost << ")");
  SolveStage stage;
  stage.iterations = static_cast<int>(summary.iterations.size()) - 1;  // the first entry is the start
  stage.converged = summary.termination_type == ceres::CONVERGENCE || stall.stopped();
  stage.at_iteration_limit = summary.termination_type == ceres::NO_CONVERGENCE && stage.iterations >= max_iterations;
  stage.message = stall.stopped() ? StrCat("Cost tolerance reached: the lowest cost improved by less than ",
                                           kCostStallTolerance, " over the last ", kCostStallWindow, " accepted steps")
                                  : summary.message;
  return stage;
}

// ---------------------------------------------------------------------------------------------

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

bool Usable(const MarkerSet& m) {
  for (int id : {kWristMarker, kPalmMarker, kMiddleTip}) {
    if (!m.position_mm[id] || !m.position_mm[id]->allFinite()) return false;
  }
  return true;
}

// The prior over the calibrated dimensions: the population's, with a floor of (1 mm)^2 (1 deg^2 for
// the yaw) on the diagonal, since the sampler keeps some of them fixed and real hands do not.
struct CalibrationPrior {
  Eigen::VectorXd mean;
  Eigen::MatrixXd covariance;  // calibrated dims
  Eigen::MatrixXd sqrt_information;
};
constexpr double kPriorFloorSd = 1.0;

CalibrationPrior MakePrior() {
  const ShapePopulation& pop = SampledShapePopulation();
  const std::vector<int>& dims = CalibratedShapeDims();
  const int n = static_cast<int>(dims.size());
  CalibrationPrior prior;
  prior.mean.resize(n);
  prior.covariance.resize(n, n);
  for (int i = 0; i < n; ++i) {
    prior.mean[i] = pop.mean[dims[i]];
    for (int j = 0; j < n; ++j) prior.covariance(i, j) = pop.covariance(dims[i], dims[j]);
    prior.covariance(i, i) += kPriorFloorSd * kPriorFloorSd;
  }
  const Eigen::MatrixXd information = prior.covariance.inverse();
  prior.sqrt_information = Eigen::LLT<Eigen::MatrixXd>(information).matrixU();
  return prior;
}
const CalibrationPrior& Prior() {
  static const CalibrationPrior prior = MakePrior();
  return prior;
}

// Conditional mean of the dimensions the markers do not see (palm width and length) given the
// calibrated ones, from the population (a Gaussian regression).
void ConditionUnseen(const Eigen::VectorXd& calibrated, ShapeVector* v) {
  const ShapePopulation& pop = SampledShapePopulation();
  const std::vector<int>& dims = CalibratedShapeDims();
  const int n = static_cast<int>(dims.size());
  Eigen::MatrixXd s_cc(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) s_cc(i, j) = pop.covariance(dims[i], dims[j]);
    s_cc(i, i) += kPriorFloorSd * kPriorFloorSd;
  }
  Eigen::VectorXd delta(n);
  for (int i = 0; i < n; ++i) delta[i] = calibrated[i] - pop.mean[dims[i]];
  const Eigen::VectorXd weights = s_cc.ldlt().solve(delta);
  for (int unseen : {40, 41}) {  // palm width, palm length
    double value = pop.mean[unseen];
    for (int i = 0; i < n; ++i) value += pop.covariance(unseen, dims[i]) * weights[i];
    (*v)[unseen] = value;
  }
}

struct Frame {
  int input_index = 0;
  const MarkerSet* markers = nullptr;
  Eigen::Matrix3d rotation0;
  std::array<double, kFrameBlockSize> x{};
};

}  // namespace

void CalibrationOptions::Check() const {
  HANDFIT_CHECK(std::isfinite(marker_noise_mm) && marker_noise_mm > 0 && marker_noise_mm <= 100,
                "calibration: marker noise " << marker_noise_mm << " mm outside (0, 100]");
  HANDFIT_CHECK(min_frames >= 5, "calibration: min_frames " << min_frames << " < 5");
  HANDFIT_CHECK(std::isfinite(min_flexion_range_deg) && min_flexion_range_deg >= 0 && min_flexion_range_deg <= 90,
                "calibration: min_flexion_range_deg " << min_flexion_range_deg << " outside [0, 90]");
  HANDFIT_CHECK(flat_frames >= 0, "calibration: flat_frames " << flat_frames << " < 0");
  HANDFIT_CHECK(std::isfinite(flat_prior_sd_deg) && flat_prior_sd_deg > 0 && flat_prior_sd_deg <= 30,
                "calibration: flat_prior_sd_deg " << flat_prior_sd_deg << " outside (0, 30]");
  HANDFIT_CHECK(std::isfinite(outlier_sd) && outlier_sd >= 0 && outlier_sd <= 100,
                "calibration: outlier_sd " << outlier_sd << " outside [0, 100]");
  HANDFIT_CHECK(max_iterations >= 1 && max_iterations <= 10000,
                "calibration: max_iterations " << max_iterations << " outside [1, 10000]");
  HANDFIT_CHECK(num_threads >= 1 && num_threads <= 256,
                "calibration: num_threads " << num_threads << " outside [1, 256]");
}

const std::vector<int>& CalibratedShapeDims() {
  static const std::vector<int> dims = [] {
    std::vector<int> d;
    for (const ShapeBlock& b : Blocks()) d.insert(d.end(), b.dims.begin(), b.dims.end());
    return d;
  }();
  return dims;
}

std::array<Eigen::Vector3d, kNumMarkers> ShapeMarkerSites(const HandShape& shape, const ReducedPose& pose) {
  const HandModel model(shape);
  const HandPose full = ToFull(model, pose);
  const Eigen::Isometry3d world_from_wrist = full.WorldFromWrist();
  std::array<Eigen::Vector3d, kNumMarkers> sites;
  sites[kWristMarker] = world_from_wrist * shape.wrist_marker_in_wrist;
  sites[kPalmMarker] = world_from_wrist * shape.palm_marker_in_wrist;
  const HandConstraints& c = model.constraints();
  for (Finger f : kAllFingers) {
    const int i = FingerIndex(f);
    const FingerReducedParams rp = ReducedParamsOf(f);
    Eigen::Vector3d tip;
    if (f == Finger::kThumb) {
      tip = ThumbTipMarkerInWrist<double>(shape.phalanx_mm[i].data(), shape.cmc_in_wrist[i],
                                          DegToRad(shape.thumb_base_yaw_deg), pose[rp.abd], pose[rp.flex], pose[rp.pip],
                                          shape.tip_marker_offset_mm, c);
    } else {
      tip = FingerTipMarkerInWrist<double>(shape.phalanx_mm[i].data(), shape.cmc_in_wrist[i], shape.mcp_in_wrist[i],
                                           rp.abd >= 0 ? pose[rp.abd] : 0.0, pose[rp.flex], pose[rp.pip],
                                           shape.tip_marker_offset_mm, c);
    }
    sites[kThumbTip + i] = world_from_wrist * tip;
  }
  return sites;
}

namespace {

// Initial poses: `refined` at each usable frame's own estimated scale, then again at the median.
struct InitialFits {
  double hand_scale = 1.0;
  std::vector<FitResult> fits;  // per usable frame
};

InitialFits FitFramesWithTheDefaultHand(const std::vector<const MarkerSet*>& frames,
                                        const std::optional<HandShape>& initial_shape) {
  InitialFits out;
  const HandFitter unit(HandModel(initial_shape.value_or(HandShape::Default())));
  FitOptions options;
  options.method = FitMethod::kRefined;
  options.auto_hand_scale = true;
  options.record_error_steps = false;
  // The median over about kScaleFrames frames spread over the sequence (every frame's scale fit
  // costs as much as the rest of the set-up); over the others too if none of them fits.
  constexpr size_t kScaleFrames = 25;
  const size_t stride = std::max<size_t>(1, frames.size() / kScaleFrames);
  std::vector<double> scales;
  for (size_t pass = 0; pass < 2 && scales.empty(); ++pass) {
    for (size_t i = 0; i < frames.size(); ++i) {
      if ((i % stride == 0) == (pass == 1)) continue;
      const FitResult fit = unit.Fit(*frames[i], options);
      if (fit.status != FitStatus::kFailed) scales.push_back(fit.hand_scale);
    }
  }
  HANDFIT_CHECK(!scales.empty(), "calibration: no frame could be fitted with the default hand");
  out.hand_scale = Median(scales);
  options.auto_hand_scale = false;
  options.hand_scale = out.hand_scale;
  for (const MarkerSet* m : frames) out.fits.push_back(unit.Fit(*m, options));
  return out;
}

// The largest flexion range (MP or PIP / IP, deg) of each finger over the fits.
std::array<double, kNumFingers> FlexionRanges(const std::vector<FitResult>& fits) {
  std::array<double, kNumFingers> range{};
  for (Finger f : kAllFingers) {
    const int flex = f == Finger::kThumb ? kThumbMcpFlex : FirstDof(f) + 1;
    const int pip = f == Finger::kThumb ? kThumbIp : FirstDof(f) + 2;
    for (int dof : {flex, pip}) {
      double lo = 1e9, hi = -1e9;
      for (const FitResult& fit : fits) {
        if (fit.status == FitStatus::kFailed) continue;
        lo = std::min(lo, fit.pose[dof]);
        hi = std::max(hi, fit.pose[dof]);
      }
      range[FingerIndex(f)] = std::max(range[FingerIndex(f)], RadToDeg(hi - lo));
    }
  }
  return range;
}

std::string MissingSummary(const std::vector<MarkerSet>& frames) {
  std::string text;
  for (int id : {kWristMarker, kPalmMarker, kMiddleTip}) {
    int missing = 0;
    for (const MarkerSet& m : frames) missing += !m.position_mm[id] || !m.position_mm[id]->allFinite();
    if (missing > 0) text += StrCat(text.empty() ? "" : ", ", MarkerNames()[id], " missing in ", missing);
  }
  return text;
}

// Posterior covariance of the calibrated dimensions: the Gauss-Newton Hessian of the whole problem
// with every frame's block eliminated (its Schur complement), inverted.
Eigen::MatrixXd PosteriorCovariance(const std::vector<std::vector<std::pair<ceres::CostFunction*, int>>>& costs,
                                    const std::vector<std::vector<ceres::CostFunction*>>& frame_costs,
                                    std::vector<Frame>& frames,
                                    const std::array<std::span<double>, kNumFingers + 1>& blocks,
                                    const Eigen::MatrixXd& prior_information, const ceres::LossFunction* loss) {
  const int n = static_cast<int>(CalibratedShapeDims().size());
  std::array<int, kNumFingers + 1> offset{};
  for (int b = 1; b <= kNumFingers; ++b) offset[b] = offset[b - 1] + static_cast<int>(blocks[b - 1].size());
  Eigen::MatrixXd schur = prior_information;
  for (size_t k = 0; k < frames.size(); ++k) {
    Eigen::Matrix<double, kFrameBlockSize, kFrameBlockSize> h_pp =
        Eigen::Matrix<double, kFrameBlockSize, kFrameBlockSize>::Zero();
    Eigen::MatrixXd h_ps = Eigen::MatrixXd::Zero(kFrameBlockSize, n);
    for (const auto& [cost, block] : costs[k]) {
      const int width = static_cast<int>(blocks[block].size());
      Eigen::Matrix<double, 3, kFrameBlockSize, Eigen::RowMajor> j_p;
      Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor> j_s(3, width);
      double residual[3];
      const double* params[2] = {frames[k].x.data(), blocks[block].data()};
      double* jacobians[2] = {j_p.data(), j_s.data()};
      cost->Evaluate(params, residual, jacobians);
      // A robustified marker informs in proportion to its weight rho'(s) (Ceres' loss functions).
      if (loss != nullptr) {
        double rho[3];
        loss->Evaluate(residual[0] * residual[0] + residual[1] * residual[1] + residual[2] * residual[2], rho);
        const double root = std::sqrt(rho[1]);
        j_p *= root;
        j_s *= root;
      }
      h_pp += j_p.transpose() * j_p;
      h_ps.middleCols(offset[block], width) += j_p.transpose() * j_s;
      schur.block(offset[block], offset[block], width, width) += j_s.transpose() * j_s;
    }
    for (const ceres::CostFunction* cost : frame_costs[k]) {  // the joint limits, the flat hand
      const int rows = cost->num_residuals();
      Eigen::Matrix<double, Eigen::Dynamic, kFrameBlockSize, Eigen::RowMajor> j(rows, kFrameBlockSize);
      std::vector<double> residual(rows);
      const double* params[1] = {frames[k].x.data()};
      double* jacobians[1] = {j.data()};
      cost->Evaluate(params, residual.data(), jacobians);
      h_pp += j.transpose() * j;
    }
    // A frame block can be singular (a finger whose tip is missing): damp it slightly.
    h_pp.diagonal().array() += 1e-9 * (1.0 + h_pp.diagonal().maxCoeff());
    schur -= h_ps.transpose() * h_pp.ldlt().solve(h_ps);
  }
  return schur.ldlt().solve(Eigen::MatrixXd::Identity(n, n));
}

}  // namespace

CalibrationResult CalibrateHandShape(const std::vector<MarkerSet>& input, const CalibrationOptions& options) {
  options.Check();
  const auto t_start = std::chrono::steady_clock::now();
  std::vector<MarkerSet> mirrored;
  if (options.side == Side::kLeft) {
    for (const MarkerSet& m : input) mirrored.push_back(MirrorMarkers(m));
  }
  const std::vector<MarkerSet>& all = options.side == Side::kLeft ? mirrored : input;

  CalibrationResult result;
  result.frame_used.assign(all.size(), false);
  result.poses.assign(all.size(), HandPose());
  std::vector<const MarkerSet*> usable;
  std::vector<int> usable_index;
  for (size_t i = 0; i < all.size(); ++i) {
    if (Usable(all[i])) {
      usable.push_back(&all[i]);
      usable_index.push_back(static_cast<int>(i));
    }
  }
  HANDFIT_CHECK(options.flat_frames <= static_cast<int>(all.size()),
                "calibration: " << options.flat_frames << " flat-hand frames asked for, but the sequence has only "
                                << all.size() << " frames");
  HANDFIT_CHECK(static_cast<int>(usable.size()) >= options.min_frames,
                "calibration needs at least "
                    << options.min_frames << " frames with the wrist, palm and middle markers; " << usable.size()
                    << " of " << all.size() << " have them" << (all.empty() ? "" : " (" + MissingSummary(all) + ")"));
  const InitialFits initial = FitFramesWithTheDefaultHand(usable, options.initial_shape);
  result.initial_hand_scale = initial.hand_scale;
  const std::array<double, kNumFingers> ranges = FlexionRanges(initial.fits);
  const double best_range = *std::max_element(ranges.begin(), ranges.end());
  HANDFIT_CHECK(best_range >= options.min_flexion_range_deg,
                "calibration needs finger motion: no finger flexes by more than "
                    << best_range << " deg over the sequence (at least " << options.min_flexion_range_deg
                    << " deg needed); record a range of motion: each finger bending and straightening (docs/hands.md)");
  for (Finger f : kAllFingers) {
    if (ranges[FingerIndex(f)] < options.min_flexion_range_deg) {
      result.notes.push_back(StrCat(FingerName(f), " flexes by only ", ranges[FingerIndex(f)],
                                    " deg: its phalanges stay near the population's given the other fingers"));
    }
  }

  // Parameter blocks: the shape at the initial scale (the tip marker offset is the marker's, not
  // scaled), then one block per frame.
  const double tip_offset_mm = HandShape::Default().tip_marker_offset_mm;
  ShapeVector theta0 = ShapeToVector(options.initial_shape.value_or(HandShape::Default()));
  for (int d = 0; d < kNumShapeDims; ++d) {
    if (d != kYaw && d != kNumShapeDims - 1) theta0[d] *= initial.hand_scale;
  }
  // One buffer, blocks in block order: Ceres orders the blocks of an elimination group by address,
  // so separate allocations would make the solve (and its last digits) depend on the heap.
  std::vector<double> shape_values;
  for (const ShapeBlock& block : Blocks()) {
    for (int d : block.dims) shape_values.push_back(theta0[d]);
  }
  std::array<std::span<double>, kNumFingers + 1> blocks;
  for (size_t b = 0, offset = 0; b < Blocks().size(); offset += Blocks()[b].dims.size(), ++b) {
    blocks[b] = std::span<double>(shape_values).subspan(offset, Blocks()[b].dims.size());
  }
  std::vector<Frame> frames;
  for (size_t i = 0; i < usable.size(); ++i) {
    const FitResult& fit = initial.fits[i];
    if (fit.status == FitStatus::kFailed) continue;
    Frame fr;
    fr.input_index = usable_index[i];
    fr.markers = usable[i];
    const Eigen::Isometry3d world_from_wrist = fit.pose.WorldFromWrist();
    fr.rotation0 = world_from_wrist.linear();
    for (int a = 0; a < 3; ++a) fr.x[3 + a] = world_from_wrist.translation()[a];
    const HandModel unit;
    const ReducedPose reduced = ToReduced(unit, fit.pose, 1e-6);
    for (int r = kRThumbCmcRot; r < kNumReduced; ++r) fr.x[r] = reduced[r];
    frames.push_back(fr);
  }

  // One loss for every marker block, owned here: Huber's first, then Cauchy's (below).
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  const std::unique_ptr<ceres::LossFunctionWrapper> marker_loss(
      options.outlier_sd > 0
          ? new ceres::LossFunctionWrapper(new ceres::HuberLoss(options.outlier_sd), ceres::TAKE_OWNERSHIP)
          : nullptr);
  const HandModel right;
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(right);
  const double inv_sigma = 1.0 / options.marker_noise_mm;
  std::vector<std::vector<std::pair<ceres::CostFunction*, int>>> costs(frames.size());
  std::vector<std::vector<ceres::CostFunction*>> frame_costs(frames.size());
  ceres::ParameterBlockOrdering* ordering = new ceres::ParameterBlockOrdering;
  for (size_t k = 0; k < frames.size(); ++k) {
    Frame& fr = frames[k];
    double* x = fr.x.data();
    const auto add = [&](ceres::CostFunction* cost, int block) {
      problem.AddResidualBlock(cost, marker_loss.get(), x, blocks[block].data());
      costs[k].push_back({cost, block});
    };
    const auto& p = fr.markers->position_mm;
    add(new calibration_internal::PalmSiteCost(true, fr.rotation0, *p[kWristMarker], inv_sigma), kPalmBlock);
    add(new calibration_internal::PalmSiteCost(false, fr.rotation0, *p[kPalmMarker], inv_sigma), kPalmBlock);
    for (Finger f : kAllFingers) {
      const auto& tip = p[kThumbTip + FingerIndex(f)];
      if (!tip || !tip->allFinite()) continue;
      add(calibration_internal::NewTipMarkerCost(f, fr.rotation0, *tip, inv_sigma, tip_offset_mm, right.constraints()),
          FingerIndex(f));
    }
    frame_costs[k].push_back(new JointLimitCost(limits, kLimitScaleRad, kLimitRoundingRad));
    if (fr.input_index < options.flat_frames)
      frame_costs[k].push_back(new FlatHandCost(DegToRad(options.flat_prior_sd_deg)));
    for (ceres::CostFunction* cost : frame_costs[k]) problem.AddResidualBlock(cost, nullptr, x);
    ordering->AddElementToGroup(x, 0);
  }
  const CalibrationPrior& prior = Prior();
  std::vector<double*> shape_blocks;
  for (const std::span<double>& b : blocks) {
    shape_blocks.push_back(b.data());
    ordering->AddElementToGroup(b.data(), 1);
  }
  problem.AddResidualBlock(new ShapePriorCost(prior.sqrt_information, prior.mean), nullptr, shape_blocks);

  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_SCHUR;
  solver.linear_solver_ordering.reset(ordering);
  solver.num_threads = options.num_threads;
  // Frames pressing against a joint limit (a straight finger, a fist) meet the penalty's kink: a
  // step that crosses many limits at once is rejected, and a monotone Levenberg-Marquardt then
  // crawls (about 350 iterations on the benchmark's sequence); accepting a few steps that raise the
  // cost converges in well under half of that (docs/hands.md, "Solver").
  solver.use_nonmonotonic_steps = true;
  // Stop when a step changes the cost by less than 1e-7 of itself, or when CostStallCallback
  // stops it, whichever comes first (docs/hands.md, "Solver").
  solver.function_tolerance = 1e-7;
  solver.gradient_tolerance = 1e-10;
  solver.parameter_tolerance = 1e-9;
  solver.logging_type = ceres::SILENT;
  // Robust weights in two stages: Huber's loss (linear beyond outlier_sd) reaches the minimum
  // without ignoring any marker while the poses are still far from it; Cauchy's, from there,
  // discounts the markers left far off (docs/hands.md, "Robust weights"). Cauchy's alone settled a
  // noise-free hand with some markers ignored.
  SolveStage stage = Solve(solver, options.max_iterations, &problem);
  int iterations = stage.iterations;
  if (marker_loss != nullptr && !stage.at_iteration_limit && iterations < options.max_iterations) {
    marker_loss->Reset(new ceres::CauchyLoss(options.outlier_sd), ceres::TAKE_OWNERSHIP);
    stage = Solve(solver, options.max_iterations - iterations, &problem);
    iterations += stage.iterations;
  }
  result.iterations = iterations;
  result.converged = stage.converged;
  result.stopped_at_iteration_limit = stage.at_iteration_limit;
  result.solver_message = stage.message;

  // The shape: calibrated dimensions, the unseen ones conditioned on them.
  Eigen::VectorXd calibrated(static_cast<int>(CalibratedShapeDims().size()));
  ShapeVector v = theta0;
  {
    int k = 0;
    for (size_t b = 0; b < Blocks().size(); ++b) {
      for (size_t j = 0; j < Blocks()[b].dims.size(); ++j) {
        calibrated[k++] = blocks[b][j];
        v[Blocks()[b].dims[j]] = blocks[b][j];
      }
    }
  }
  v[kNumShapeDims - 1] = tip_offset_mm;
  ConditionUnseen(calibrated, &v);
  result.shape = ShapeFromVector(v);
  for (int d : {0, 1, 2}) result.shape.mcp_in_wrist[0][d] = 0.0;
  try {
    result.shape.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(StrCat("calibration: the sequence gives an implausible hand (", e.what(),
                                       "); check the marker labels and units"));
  }

  // Posterior sds.
  Eigen::MatrixXd information = prior.sqrt_information.transpose() * prior.sqrt_information;
  const Eigen::MatrixXd covariance =
      PosteriorCovariance(costs, frame_costs, frames, blocks, information, marker_loss.get());
  const std::vector<int>& dims = CalibratedShapeDims();
  for (size_t i = 0; i < dims.size(); ++i) {
    CalibratedDimension d;
    d.index = dims[i];
    d.name = ShapeDimNames()[dims[i]];
    d.value = calibrated[static_cast<int>(i)];
    d.prior_mean = prior.mean[static_cast<int>(i)];
    d.prior_sd = std::sqrt(prior.covariance(i, i));
    d.sd = std::sqrt(std::max(covariance(i, i), 0.0));
    d.constrained = d.sd < 0.5 * d.prior_sd;
    result.dimensions.push_back(d);
  }

  // Poses and residuals.
  const HandModel fitted(result.shape);
  double sum_sq = 0.0;
  int coordinates = 0;
  for (const Frame& fr : frames) {
    double rotated[9];
    ceres::AngleAxisToRotationMatrix(fr.x.data(), ceres::ColumnMajorAdapter3x3(rotated));
    const Eigen::Matrix3d body = Eigen::Map<const Eigen::Matrix3d>(rotated);
    Eigen::Isometry3d world_from_wrist = Eigen::Isometry3d::Identity();
    world_from_wrist.linear() = fr.rotation0 * body;
    world_from_wrist.translation() = Eigen::Vector3d(fr.x[3], fr.x[4], fr.x[5]);
    ReducedPose reduced;
    for (int r = kRThumbCmcRot; r < kNumReduced; ++r) reduced[r] = fr.x[r];
    HandPose pose = ToFull(fitted, reduced);
    pose.SetWorldFromWrist(world_from_wrist);
    const HandKinematics kin = ForwardKinematics(fitted, pose);
    for (int m = 0; m < kNumMarkers; ++m) {
      const auto& p = fr.markers->position_mm[m];
      if (!p || !p->allFinite()) continue;
      sum_sq += (kin.markers[m] - *p).squaredNorm();
      coordinates += 3;
    }
    result.poses[fr.input_index] = options.side == Side::kLeft ? MirrorWristPose(pose) : pose;
    result.frame_used[fr.input_index] = true;
  }
  result.frames_used = static_cast<int>(frames.size());
  result.rms_marker_residual_mm = coordinates > 0 ? std::sqrt(sum_sq / coordinates) : 0.0;
  for (Finger f : kAllFingers) {
    int seen = 0;
    for (const Frame& fr : frames) seen += fr.markers->position_mm[kThumbTip + FingerIndex(f)].has_value();
    if (seen == 0)
      result.notes.push_back(FingerName(f) + " tip missing in every frame: its dimensions are the population's");
  }
  result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return result;
}

}  // namespace handfit
