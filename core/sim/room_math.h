// Small helpers shared by the simulator's renderers (private to core/sim): the random numbers behind every noise
// model, and easing.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace hipnav::sim::detail {

constexpr double kPi = 3.14159265358979323846;

// Random stream ids: each stream and frame draws from its own generator, so frames are reproducible in any order.
enum RandomStream : std::uint64_t { kTofRandom = 1, kStereoRandom = 3, kDigitizerRandom = 4, kColorRandom = 5,
                                    kPvRandom = 6, kDrillRandom = 7, kHeadsetRandom = 8, kFramePoseRandom = 9, kDepthRowRandom = 16 };

// xoshiro256** (Blackman & Vigna) with the Ziggurat method for normal deviates (Marsaglia & Tsang, J. Stat. Softw.
// 2000, 128 layers; the layer index and the value take separate bits, as Doornik 2005 advises). Several times
// faster than std::mt19937_64 with std::normal_distribution, which dominated the per-pixel noise of the sensor
// models, and the same on every standard library.
class SimRandom {
 public:
  explicit SimRandom(std::uint64_t seed) {
    for (auto& s : state_) {  // splitmix64 fills the state
      seed += 0x9E3779B97F4A7C15ull;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
      s = z ^ (z >> 31);
    }
  }
  std::uint64_t next() {
    const std::uint64_t result = rotl(state_[1] * 5, 7) * 9;
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = rotl(state_[3], 45);
    return result;
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  std::uint64_t below(std::uint64_t n) { return static_cast<std::uint64_t>(uniform() * static_cast<double>(n)); }
  double gauss() {
    const Tables& z = tables();
    for (;;) {
      const std::uint64_t bits = next();
      const int layer = static_cast<int>(bits & 127);
      const auto h = static_cast<std::int32_t>(bits >> 32);
      const double x = h * z.w[layer];
      if (static_cast<std::uint32_t>(std::abs(static_cast<std::int64_t>(h))) < z.k[layer]) return x;  // inside the box
      if (layer == 0) {  // the tail beyond r
        double tx, ty;
        do {
          tx = -std::log(1.0 - uniform()) / kR;
          ty = -std::log(1.0 - uniform());
        } while (ty + ty < tx * tx);
        return h > 0 ? kR + tx : -kR - tx;
      }
      if (z.f[layer] + uniform() * (z.f[layer - 1] - z.f[layer]) < std::exp(-0.5 * x * x)) return x;
    }
  }

 private:
  static constexpr double kR = 3.442619855899;
  struct Tables {
    std::array<std::uint32_t, 128> k{};
    std::array<double, 128> w{}, f{};
    Tables() {
      const double m1 = 2147483648.0, vn = 9.91256303526217e-3;
      double dn = kR, tn = dn;
      const double q = vn / std::exp(-0.5 * dn * dn);
      k[0] = static_cast<std::uint32_t>((dn / q) * m1);
      k[1] = 0;
      w[0] = q / m1;
      w[127] = dn / m1;
      f[0] = 1.0;
      f[127] = std::exp(-0.5 * dn * dn);
      for (int i = 126; i >= 1; --i) {
        dn = std::sqrt(-2.0 * std::log(vn / dn + std::exp(-0.5 * dn * dn)));
        k[i + 1] = static_cast<std::uint32_t>((dn / tn) * m1);
        tn = dn;
        f[i] = std::exp(-0.5 * dn * dn);
        w[i] = dn / m1;
      }
    }
  };
  static const Tables& tables() {
    static const Tables t;
    return t;
  }
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t state_[4];
};

// Independent, reproducible random streams per (seed, stream, frame).
inline SimRandom frameRng(std::uint64_t seed, std::uint64_t stream, std::uint64_t sequence) {
  return SimRandom(seed * 0x9E3779B97F4A7C15ull + (stream << 48) + sequence);
}

inline double easeInOut(double x) { return 0.5 - 0.5 * std::cos(kPi * std::clamp(x, 0.0, 1.0)); }

}  // namespace hipnav::sim::detail
