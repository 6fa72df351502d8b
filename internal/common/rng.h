// A seeded, platform-independent random generator. Planners take one of these (never a global
// generator) so that a run is repeatable from its seed on any machine and standard library:
// std::uniform_real_distribution is implementation-defined, so the conversions are done here.
#pragma once

#include <cstdint>
#include <random>

namespace vrc {

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}

  // Uniform in [0, 1), 53 random bits.
  double Uniform01() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }
  // Uniform integer in [0, n), n > 0; Lemire's multiply-shift, bias below 2^-32 for n < 2^32.
  uint64_t UniformIndex(uint64_t n) {
    return static_cast<uint64_t>((static_cast<unsigned __int128>(engine_()) * n) >> 64);
  }
  uint64_t Next() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

}  // namespace vrc
