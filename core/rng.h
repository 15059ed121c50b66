#pragma once
// Seeded randomness. There is no global generator: every function that samples takes a
// std::mt19937_64& (or a seed). The distributions below are built from the generator's raw
// bits, so that the same seed gives the same numbers with every standard library (std::
// distributions are implementation-defined).

#include <cmath>
#include <cstdint>
#include <random>

namespace handfit {

using Rng = std::mt19937_64;

// Uniform in [0, 1), 53 random bits.
inline double Uniform01(Rng& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Uniform in [lo, hi).
inline double UniformReal(Rng& rng, double lo, double hi) { return lo + (hi - lo) * Uniform01(rng); }

// Uniform integer in [0, n), 0 < n < 2^53.
inline uint64_t UniformIndex(Rng& rng, uint64_t n) {
  const auto i = static_cast<uint64_t>(Uniform01(rng) * static_cast<double>(n));
  return i < n ? i : n - 1;
}

// Standard normal by Box-Muller on our own uniforms.
inline double StandardNormal(Rng& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]: log is finite
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
}

// A generator for item `index` of a stream seeded by `seed`: item i depends only on (seed, i),
// which is what makes sharded runs byte-identical to unsharded ones.
inline Rng RngForItem(uint64_t seed, uint64_t index) {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
                    static_cast<uint32_t>(index), static_cast<uint32_t>(index >> 32), 0x68616e64u};
  return Rng(seq);
}

}  // namespace handfit
