// AddImageNoise (dataset/sample_renderer.h): each byte takes the next 12-bit slice of the seeded
// generator's draws (five per 64-bit draw, lowest first) as an index into the rounded normal
// quantiles times sigma, clamped to [0, 255]. Checked against that definition written per byte,
// for image sizes that are and are not multiples of five bytes, and for its statistics.

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "core/rng.h"
#include "dataset/sample_renderer.h"

namespace handfit::dataset {
namespace {

ImageRgb8 Ramp(int width, int height) {
  ImageRgb8 image(width, height);
  for (size_t i = 0; i < image.data.size(); ++i) image.data[i] = static_cast<uint8_t>((i * 37) % 256);
  return image;
}

// round(sigma x the standard normal's quantile at (slice + 0.5) / 4096), by bisection on its CDF.
int SliceOffset(double sigma, uint64_t slice) {
  const double p = (static_cast<double>(slice) + 0.5) / 4096.0;
  double lo = -6, hi = 6;
  for (int it = 0; it < 80; ++it) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return static_cast<int>(std::lround(sigma * 0.5 * (lo + hi)));
}

TEST(ImageNoise, EveryByteTakesTheNextTwelveBitSlice) {
  constexpr double kSigma = 2.0;
  constexpr uint64_t kSeed = 77;
  for (int width : {1, 2, 3, 5, 7, 13}) {  // 9 .. 117 bytes: whole groups of five and a rest
    ImageRgb8 noisy = Ramp(width, 3);
    const ImageRgb8 clean = noisy;
    AddImageNoise(kSigma, kSeed, &noisy);
    Rng rng(kSeed);
    uint64_t bits = 0;
    int left = 0;
    for (size_t i = 0; i < clean.data.size(); ++i) {
      if (left == 0) {
        bits = rng();
        left = 5;
      }
      const int expected = std::clamp(clean.data[i] + SliceOffset(kSigma, bits & 4095), 0, 255);
      bits >>= 12;
      --left;
      ASSERT_EQ(noisy.data[i], expected) << "width " << width << ", byte " << i;
    }
  }
}

TEST(ImageNoise, HasTheRequestedSpreadAndNoBias) {
  ImageRgb8 image(200, 100);
  std::fill(image.data.begin(), image.data.end(), 128);
  AddImageNoise(2.0, 5, &image);
  double sum = 0, sum2 = 0;
  for (uint8_t v : image.data) {
    sum += v - 128.0;
    sum2 += (v - 128.0) * (v - 128.0);
  }
  const double n = static_cast<double>(image.data.size());
  EXPECT_NEAR(sum / n, 0.0, 0.02);               // 60000 draws: the mean's sd is ~0.008
  EXPECT_NEAR(std::sqrt(sum2 / n), 2.06, 0.05);  // sd 2, plus the rounding's 1/12 variance
}

TEST(ImageNoise, ZeroSigmaLeavesTheImageAlone) {
  ImageRgb8 image = Ramp(9, 4);
  const ImageRgb8 before = image;
  AddImageNoise(0.0, 3, &image);
  EXPECT_EQ(image.data, before.data);
}

}  // namespace
}  // namespace handfit::dataset
