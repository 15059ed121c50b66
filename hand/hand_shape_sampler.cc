#include "hand/hand_shape_sampler.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/check.h"

namespace handfit {
namespace {

// Pheasant & Haslegrave, Bodyspace (3rd ed., 2006), British adults aged 19-65 (docs/hands.md).
constexpr HandPopulation kFemale = {174.0, 9.0, 76.0, 4.0};
constexpr HandPopulation kMale = {189.0, 10.0, 87.0, 5.0};
constexpr double kZ95 = 1.6448536269514722;  // the normal's 95th percentile

// Individual variation (relative sds at individual_variation = 1; docs/hands.md says which are
// taken from the sources and which are choices).
constexpr double kFingerFractionSd = 0.02;   // middle finger / hand length
constexpr double kFingerRatioSd = 0.025;     // each finger against the middle finger
constexpr double kPhalanxSd = 0.04;          // each phalanx's share of its finger
constexpr double kThumbMetacarpalSd = 0.04;  // thumb metacarpal / palm length
constexpr double kMcpSpreadSd = 0.04;        // each MP joint's z against the breadth
constexpr double kMcpArchSdMm = 1.5;         // ring and little MP joints volar/dorsal of the palm plane
constexpr double kThumbYawSdDeg = 3.0;

double Normal(Rng& rng, double sd) { return sd * StandardNormal(rng); }

}  // namespace

const HandPopulation& PopulationOf(Sex sex) { return sex == Sex::kFemale ? kFemale : kMale; }
double MinSampledHandLengthMm() { return kFemale.length_mean_mm - kZ95 * kFemale.length_sd_mm; }
double MaxSampledHandLengthMm() { return kMale.length_mean_mm + kZ95 * kMale.length_sd_mm; }

void HandShapeSamplerOptions::Check() const {
  HANDFIT_CHECK(std::isfinite(female_fraction) && female_fraction >= 0.0 && female_fraction <= 1.0,
                "hand shape sampler: female_fraction " << female_fraction << " outside [0, 1]");
  HANDFIT_CHECK(std::isfinite(individual_variation) && individual_variation >= 0.0 && individual_variation <= 2.0,
                "hand shape sampler: individual_variation " << individual_variation << " outside [0, 2]");
}

const ShapePopulation& SampledShapePopulation() {
  static const ShapePopulation population = [] {
    constexpr int kDraws = 20000;
    Rng rng(0x5A4D5E7ull);
    ShapePopulation p;
    p.mean.setZero();
    p.covariance.setZero();
    std::vector<ShapeVector> draws;
    draws.reserve(kDraws);
    for (int i = 0; i < kDraws; ++i) {
      draws.push_back(ShapeToVector(SampleHandShape(rng).shape));
      p.mean += draws.back();
    }
    p.mean /= kDraws;
    for (const ShapeVector& v : draws) p.covariance += (v - p.mean) * (v - p.mean).transpose();
    p.covariance /= kDraws - 1;
    return p;
  }();
  return population;
}

double HandLengthMm(const HandShape& shape) {
  return shape.mcp_in_wrist[FingerIndex(Finger::kMiddle)].x() + shape.FingerLengthMm(Finger::kMiddle) -
         shape.wrist_marker_in_wrist.x();
}

double HandBreadthMm(const HandShape& shape) { return shape.palm_width_mm; }

SampledHand SampleHandShape(Rng& rng, const HandShapeSamplerOptions& options) {
  options.Check();
  const HandShape base = HandShape::Default();
  const double v = options.individual_variation;
  SampledHand out;
  // Rejection keeps the draw inside the truncation and inside HandShape's admissible ranges (the
  // latter never rejects at individual_variation <= 1 in practice; the loop is bounded anyway).
  for (int attempt = 0; attempt < 1000; ++attempt) {
    out.sex = Uniform01(rng) < options.female_fraction ? Sex::kFemale : Sex::kMale;
    const HandPopulation& pop = PopulationOf(out.sex);
    const double z_length = StandardNormal(rng);
    const double z_breadth =
        kLengthBreadthCorrelation * z_length +
        std::sqrt(1.0 - kLengthBreadthCorrelation * kLengthBreadthCorrelation) * StandardNormal(rng);
    out.hand_length_mm = pop.length_mean_mm + pop.length_sd_mm * z_length;
    out.hand_breadth_mm = pop.breadth_mean_mm + pop.breadth_sd_mm * z_breadth;

    HandShape& s = out.shape;
    s = base;
    // Length: the middle finger takes its (varied) share of the hand length, the palm the rest.
    const double base_finger = base.FingerLengthMm(Finger::kMiddle);
    const double base_palm_x = base.mcp_in_wrist[FingerIndex(Finger::kMiddle)].x();
    const double fraction = base_finger / (base_palm_x + base_finger) * (1.0 + Normal(rng, v * kFingerFractionSd));
    const double middle_length = out.hand_length_mm * fraction;
    const double palm = (out.hand_length_mm - middle_length) / base_palm_x;  // palm length scale
    const double breadth = out.hand_breadth_mm / base.palm_width_mm;         // palm width scale
    for (Finger f : kAllFingers) {
      const int i = FingerIndex(f);
      const double ratio = f == Finger::kMiddle ? 1.0 : 1.0 + Normal(rng, v * kFingerRatioSd);
      const double length = middle_length * base.FingerLengthMm(f) / base_finger * ratio;
      const int first = f == Finger::kThumb ? 1 : 0;  // thumb: [0] is the metacarpal
      double share_sum = 0.0;
      std::array<double, 3> share{};
      for (int j = first; j < 3; ++j) {
        share[j] = base.phalanx_mm[i][j] / base.FingerLengthMm(f) * (1.0 + Normal(rng, v * kPhalanxSd));
        share_sum += share[j];
      }
      for (int j = first; j < 3; ++j) s.phalanx_mm[i][j] = length * share[j] / share_sum;
      s.cmc_in_wrist[i] = Eigen::Vector3d(base.cmc_in_wrist[i].x() * palm, base.cmc_in_wrist[i].y() * palm,
                                          base.cmc_in_wrist[i].z() * breadth);
      if (f == Finger::kThumb) continue;
      const Eigen::Vector3d& mcp = base.mcp_in_wrist[i];
      s.mcp_in_wrist[i].x() = mcp.x() * palm;
      s.mcp_in_wrist[i].z() = f == Finger::kMiddle ? 0.0 : mcp.z() * breadth * (1.0 + Normal(rng, v * kMcpSpreadSd));
      s.mcp_in_wrist[i].y() = f == Finger::kRing || f == Finger::kLittle ? Normal(rng, v * kMcpArchSdMm) : 0.0;
    }
    s.mcp_in_wrist[FingerIndex(Finger::kMiddle)].x() = out.hand_length_mm - middle_length;
    s.phalanx_mm[0][0] = base.phalanx_mm[0][0] * palm * (1.0 + Normal(rng, v * kThumbMetacarpalSd));
    s.thumb_base_yaw_deg = base.thumb_base_yaw_deg + Normal(rng, v * kThumbYawSdDeg);
    s.palm_width_mm = out.hand_breadth_mm;
    s.palm_length_mm = base.palm_length_mm * palm;
    // The palm's thickness (the volar sites' height) follows the palm's geometric mean scale.
    const double thickness = std::sqrt(palm * breadth);
    s.wrist_marker_in_wrist = Eigen::Vector3d(0.0, base.wrist_marker_in_wrist.y() * thickness, 0.0);
    s.palm_marker_in_wrist =
        Eigen::Vector3d(base.palm_marker_in_wrist.x() * palm, base.palm_marker_in_wrist.y() * thickness,
                        base.palm_marker_in_wrist.z() * breadth);
    if (out.hand_length_mm < MinSampledHandLengthMm() || out.hand_length_mm > MaxSampledHandLengthMm()) continue;
    try {
      s.Check();
      return out;
    } catch (const std::invalid_argument&) {
      continue;
    }
  }
  HANDFIT_CHECK(false, "hand shape sampler: no valid hand in 1000 draws (individual_variation " << v << ")");
  return out;
}

}  // namespace handfit
