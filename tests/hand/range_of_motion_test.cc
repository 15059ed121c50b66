#include "hand/range_of_motion.h"

#include <cmath>
#include <stdexcept>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/units.h"
#include "hand/hand_shape_sampler.h"
#include "tests/matchers.h"

namespace handfit {
namespace {

using ::testing::HasSubstr;

constexpr double kTolMm = 1e-9;

std::vector<HandPose> Sequence(const HandModel& model, const RangeOfMotionOptions& options, uint64_t seed) {
  Rng rng(seed);
  return RangeOfMotionSequence(model, options, rng);
}

// The hold: the first flat_frames frames keep every reduced finger angle within 4 jitter sds of 0
// (the flexions, at their lower limit 0, within [0, 4 sd]) and the wrist at world_from_start; the
// motion after it starts from the open hand and reaches a fist.
TEST(RangeOfMotion, StartsWithTheHandHeldFlat) {
  Rng shape_rng(4);
  const HandModel model(SampleHandShape(shape_rng).shape);
  RangeOfMotionOptions options;
  options.world_from_start.translation() = Eigen::Vector3d(20, -10, 450);
  const std::vector<HandPose> poses = Sequence(model, options, 9);
  ASSERT_EQ(static_cast<int>(poses.size()), options.frames);
  const double bound_rad = DegToRad(4 * options.flat_jitter_deg);
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  for (int k = 0; k < options.frames; ++k) {
    const ReducedPose reduced = ToReduced(model, poses[k]);
    for (int i = kRThumbCmcRot; i < kNumReduced; ++i) {
      ASSERT_GE(reduced[i], limits[i].lower - 1e-12) << k << " " << i;
      ASSERT_LE(reduced[i], limits[i].upper + 1e-12) << k << " " << i;
      if (k < options.flat_frames) {
        EXPECT_LE(std::abs(reduced[i]), bound_rad) << "frame " << k << " angle " << i;
      }
    }
    if (k < options.flat_frames) {
      EXPECT_THAT(poses[k].WorldFromWrist().translation(), EigenNear(options.world_from_start.translation(), kTolMm));
    }
  }
  // The first moving frame is the open hand; the fist comes later (MP and PIP of the index near 90 deg).
  double most_index_flexion = 0;
  for (int k = options.flat_frames; k < options.frames; ++k) {
    const ReducedPose reduced = ToReduced(model, poses[k]);
    most_index_flexion = std::max(most_index_flexion, reduced[kRIndexMcpFlex] + reduced[kRIndexPip]);
  }
  EXPECT_GT(most_index_flexion, DegToRad(170));
}

// The thumb and the flexions of II-V reach both ends of their ranges: a fingertip marker fits any
// reachable tip by bending differently, so frames at the joint limits are what tells the calibration
// the fingers' lengths (docs/hands.md, "What a range of motion determines").
TEST(RangeOfMotion, TakesTheThumbAndTheFlexionsToBothLimits) {
  Rng shape_rng(4);
  const HandModel model(SampleHandShape(shape_rng).shape);
  const std::vector<HandPose> poses = Sequence(model, RangeOfMotionOptions(), 9);
  const std::array<JointLimit, kNumReduced> limits = ReducedLimits(model);
  for (int i : {kRThumbCmcRot, kRThumbMcpFlex, kRThumbIp, kRIndexMcpFlex, kRIndexPip, kRMiddleMcpFlex, kRMiddlePip,
                kRRingMcpFlex, kRRingPip, kRLittleMcpFlex, kRLittlePip}) {
    int at_lower = 0, at_upper = 0;
    for (const HandPose& pose : poses) {
      const double angle = ToReduced(model, pose)[i];
      at_lower += angle == limits[i].lower;
      at_upper += angle == limits[i].upper;
    }
    EXPECT_GE(at_lower, 1) << "reduced angle " << i << " at its lower limit in " << at_lower << " frames";
    EXPECT_GE(at_upper, 1) << "reduced angle " << i << " at its upper limit in " << at_upper << " frames";
  }
}

TEST(RangeOfMotion, IsSeededAndDeterministic) {
  const HandModel model;
  const RangeOfMotionOptions options;
  const std::vector<HandPose> a = Sequence(model, options, 3), b = Sequence(model, options, 3),
                              c = Sequence(model, options, 4);
  for (int k = 0; k < options.frames; ++k) {
    for (int d = 0; d < kNumDofs; ++d) ASSERT_EQ(a[k][d], b[k][d]) << k << " " << d;
  }
  int different = 0;
  for (int k = 0; k < options.frames; ++k) different += a[k][kIndexMcpFlex] != c[k][kIndexMcpFlex];
  EXPECT_GT(different, options.frames / 2);
}

TEST(RangeOfMotion, RefusesBadOptions) {
  const HandModel model;
  RangeOfMotionOptions options;
  options.frames = 15;  // fewer than flat_frames + 10
  EXPECT_THAT([&] { Sequence(model, options, 1); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("frames 15 < flat_frames + 10 = 20")));
  options = {};
  options.flat_frames = -1;
  EXPECT_THAT([&] { Sequence(model, options, 1); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("flat_frames -1")));
  options = {};
  options.flat_jitter_deg = std::nan("");
  EXPECT_THAT([&] { Sequence(model, options, 1); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("flat_jitter_deg")));
}

}  // namespace
}  // namespace handfit
