/// @file rng.h
/// @brief Seeded, independent random streams for the radio simulation (portable: no std:: distributions).
///
/// Every random quantity of the simulation comes from a stream identified by (seed, bs_id, stream id). The
/// 64-bit stream seed is the SplitMix64 finaliser (Steele, Lea, Flood, "Fast splittable pseudorandom number
/// generators", OOPSLA 2014) applied to seed, bs_id and stream id in turn:
///   s = mix(mix(mix(seed) ^ bs_id) ^ stream), mix = SplitMix64 finaliser with the golden-gamma increment.
/// Sequential streams are std::mt19937_64 seeded with s; position-addressable values (spatially consistent
/// random fields) hash (s, grid node) with the same finaliser. Uniforms and normals are computed here from the raw
/// 64-bit words (53-bit uniforms, Marsaglia's polar method), so the output is bit-identical across standard
/// libraries, not only across runs.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace til::radio {

/// Stream ids (documented, fixed: changing them changes every output).
enum class Stream : std::uint64_t {
  kChannelClusters = 1, kChannelLspField = 2, kNoise = 3,
  kNlosClusters = 4, kNlosLspField = 5, kShadowFading = 6, kLosState = 7, kRxClock = 8, kBsClock = 9,
  kRttNoise = 10,
};

/// SplitMix64 finaliser of x + golden gamma.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

/// Seed of stream `stream` of base station `bs_id` under the run seed `seed` (see the file comment).
inline std::uint64_t streamSeed(std::uint64_t seed, int bs_id, Stream stream) {
  return splitmix64(splitmix64(splitmix64(seed) ^ static_cast<std::uint64_t>(bs_id)) ^
                    static_cast<std::uint64_t>(stream));
}

/// Uniform in [0, 1) with 53 random bits.
inline double toUnit(std::uint64_t w) { return static_cast<double>(w >> 11) * 0x1.0p-53; }

/// A sequential random stream: uniforms and standard normals from std::mt19937_64.
class RandomStream {
 public:
  explicit RandomStream(std::uint64_t s = 0) : eng_(s) {}
  /// Uniform in [0, 1).
  double uniform() { return toUnit(eng_()); }
  /// Uniform in (0, 1] (safe for log()).
  double uniformPositive() { return 1.0 - uniform(); }
  /// Standard normal (Marsaglia polar method; the second value of each pair is cached).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

 private:
  std::mt19937_64 eng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// A standard normal that depends only on (stream seed, key): Box-Muller on two hashed uniforms.
inline double hashedNormal(std::uint64_t s, std::uint64_t key) {
  const std::uint64_t h1 = splitmix64(s ^ splitmix64(key));
  const std::uint64_t h2 = splitmix64(h1);
  const double u1 = 1.0 - toUnit(h1);  // (0, 1]
  const double u2 = toUnit(h2);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

}  // namespace til::radio
