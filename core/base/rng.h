// Rng: the one random generator type of socnav.
//
// Every sampler owns an Rng seeded from the job's root seed (per-environment seed = root + index), so the
// same seed gives the same results whatever the thread count. The distributions are written out here rather
// than taken from <random>, whose distributions differ between standard libraries.
#pragma once

#include <cmath>
#include <cstdint>

namespace socnav {

// SplitMix64: mixes a seed into a well-spread 64-bit value; also used to derive child seeds.
inline uint64_t SplitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Derives an independent seed for a named stream (e.g. the environment index) of a root seed.
inline uint64_t DeriveSeed(uint64_t root, uint64_t stream) {
  uint64_t s = root ^ (0x632be59bd9b4e019ULL * (stream + 1));
  SplitMix64(s);
  return SplitMix64(s);
}

// xoshiro256** generator (Blackman and Vigna), seeded through SplitMix64.
class Rng {
 public:
  explicit Rng(uint64_t seed = 0) { Seed(seed); }

  void Seed(uint64_t seed) {
    uint64_t s = seed;
    for (auto& word : s_) word = SplitMix64(s);
  }

  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  // Uniform in [0, 1), 53 bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n); n must be positive.
  uint64_t Index(uint64_t n) { return static_cast<uint64_t>(Uniform() * static_cast<double>(n)) % n; }
  // Standard normal (Box-Muller, one value per call).
  double Normal() {
    double u1 = Uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * Uniform());
  }

  // The full state, for checkpoints.
  struct State { uint64_t s[4]; };
  State GetState() const { return {{s_[0], s_[1], s_[2], s_[3]}}; }
  void SetState(const State& st) { for (int i = 0; i < 4; ++i) s_[i] = st.s[i]; }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace socnav
