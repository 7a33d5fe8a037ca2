// Seeded, platform-independent random numbers for the simulator.
//
// std::normal_distribution and friends are implementation-defined, so the same seed could give different frames
// with another standard library. Everything random in optix_sim goes through these few functions instead, so a
// seed means the same bytes everywhere.
#pragma once

#include <cmath>
#include <cstdint>

namespace optix::sim {

/// SplitMix64 finalizer: a high-quality 64-bit mix (Steele, Lea, Flood 2014).
inline std::uint64_t Mix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// Hash of a seed and up to three integer coordinates (tile or cell indices, frame numbers, ...).
inline std::uint64_t HashCombine(std::uint64_t seed, std::int64_t a, std::int64_t b = 0, std::int64_t c = 0) {
  std::uint64_t h = Mix64(seed);
  h = Mix64(h ^ static_cast<std::uint64_t>(a));
  h = Mix64(h ^ (static_cast<std::uint64_t>(b) * 0x632BE59BD9B4E019ull));
  h = Mix64(h ^ (static_cast<std::uint64_t>(c) * 0x85157AF5ull));
  return h;
}

/// Small deterministic generator (SplitMix64 stream).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}

  std::uint64_t NextU64() {
    state_ += 0x9E3779B97F4A7C15ull;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(NextU64() >> 11) * (1.0 / 9007199254740992.0); }
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [0, n), n > 0.
  std::uint64_t Below(std::uint64_t n) { return NextU64() % n; }
  /// Standard normal (Box-Muller; both values are not cached so the stream stays simple to reason about).
  double Normal() {
    double u1 = Uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  /// Poisson-distributed count with the given mean (inversion for small means, normal approximation above 60).
  int Poisson(double mean) {
    if (!(mean > 0.0)) return 0;
    if (mean > 60.0) {
      const double v = std::round(mean + std::sqrt(mean) * Normal());
      return v < 0.0 ? 0 : static_cast<int>(v);
    }
    const double limit = std::exp(-mean);
    double product = Uniform();
    int count = 0;
    while (product > limit) {
      ++count;
      product *= Uniform();
    }
    return count;
  }

 private:
  std::uint64_t state_;
};

}  // namespace optix::sim
