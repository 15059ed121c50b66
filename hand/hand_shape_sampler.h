#pragma once
// Plausible adult hands: a seeded sampler of hand shapes (hand/hand_shape.h) from published
// anthropometry. docs/hands.md, "The shape sampler", cites the sources and derives every number.
//
// A draw: the sex (female_fraction), then hand length (wrist crease to the tip of the middle
// finger) and hand breadth (across the MP joints) from that sex's normal distributions with a
// within-sex correlation, hand length truncated to [5th-percentile female, 95th-percentile male];
// then the shape follows them: every palm and finger length with the hand length, every width with
// the breadth, so a long hand has long fingers and a broad hand a broad palm, plus independent
// individual variation of the finger-to-palm split, of each finger against the middle finger, of
// the phalanx proportions, of the MP joints' arch and of the thumb. Deterministic: the same Rng
// state gives the same hand on every platform (core/rng.h).

#include "core/rng.h"
#include "hand/hand_shape.h"

namespace handfit {

enum class Sex { kFemale, kMale };

// One sex's hand length and breadth (normal), mm.
struct HandPopulation {
  double length_mean_mm, length_sd_mm;
  double breadth_mean_mm, breadth_sd_mm;
};
// The sources' adult values (docs/hands.md).
const HandPopulation& PopulationOf(Sex sex);
// Within-sex correlation of hand length and breadth.
inline constexpr double kLengthBreadthCorrelation = 0.6;
// The hand-length truncation, mm: the 5th-percentile female and the 95th-percentile male.
double MinSampledHandLengthMm();
double MaxSampledHandLengthMm();

struct HandShapeSamplerOptions {
  double female_fraction = 0.5;  // [0, 1]
  // Multiplies every individual (size-independent) variation: 0 gives hands that differ in length
  // and breadth only (the default shape's proportions), 1 the sources' variation. [0, 2].
  double individual_variation = 1.0;
  void Check() const;  // throws std::invalid_argument naming the value
};

struct SampledHand {
  HandShape shape;
  Sex sex = Sex::kFemale;
  double hand_length_mm = 0.0;   // as drawn; HandLengthMm(shape) equals it up to rounding
  double hand_breadth_mm = 0.0;  // as drawn; HandBreadthMm(shape) equals it
};

SampledHand SampleHandShape(Rng& rng, const HandShapeSamplerOptions& options = {});

// The sampled population's shape vector (hand/hand_shape.h ShapeToVector): mean and covariance
// over 20 000 draws of SampleHandShape (default options, a fixed seed), computed once. The prior of
// subject calibration (fitter/calibration.h). Dimensions the sampler does not vary (the frame's
// zeros, the tip marker offset) have zero variance.
struct ShapePopulation {
  ShapeVector mean;
  Eigen::Matrix<double, kNumShapeDims, kNumShapeDims> covariance;
};
const ShapePopulation& SampledShapePopulation();

// The anthropometric measurements of a shape, as the sources define them: hand length from the
// wrist crease (marker site a's x) to the middle fingertip; hand breadth = the palm's width.
double HandLengthMm(const HandShape& shape);
double HandBreadthMm(const HandShape& shape);

}  // namespace handfit
