#pragma once

// The MakeHuman importer's random numbers: deterministic across standard libraries (whose
// distributions differ between versions), so that a seed gives the same subjects and poses
// everywhere. Internal to the MakeHuman importer.

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace scape::makehuman_internal {

// Uniform in [0, 1), from the generator's top 53 bits.
inline double Uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// Uniform in [lo, hi).
inline double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * Uniform01(rng);
}

// Standard normal (Box–Muller, one value per two uniforms).
inline double Normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

// N(mean, sd²) clamped into [lo, hi].
inline double ClampedNormal(std::mt19937_64& rng, double mean, double sd, double lo, double hi) {
  return std::clamp(mean + sd * Normal(rng), lo, hi);
}

}  // namespace scape::makehuman_internal
