#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace bev::synth {

// SplitMix64 step (Steele, Lea & Flood 2014). We use our own generator and
// distributions because std:: distributions differ between standard libraries,
// and synthetic datasets must be byte-identical everywhere for a given seed.
inline std::uint64_t Mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// FNV-1a of `text`, then mixed: a stable 64-bit key for names.
inline std::uint64_t HashString(std::string_view text) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const char c : text) h = (h ^ static_cast<unsigned char>(c)) * 0x100000001b3ULL;
  return Mix64(h);
}

// Seed for a named sub-stream, so that adding draws in one part of the
// generator does not shift another part's numbers.
inline std::uint64_t SubSeed(std::uint64_t seed, std::string_view name, std::uint64_t index = 0) {
  return Mix64(Mix64(seed ^ HashString(name)) + index);
}

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t Next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return Mix64(state_);
  }
  // Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n); n > 0. The modulo bias (< 2^-40 for our n) is irrelevant here.
  int Below(int n) { return static_cast<int>(Next() % static_cast<std::uint64_t>(n)); }
  bool Chance(double p) { return Uniform() < p; }

 private:
  std::uint64_t state_;
};

// A 32-hex-digit token (like nuScenes') determined by seed and a unique key.
inline std::string Token(std::uint64_t seed, std::string_view key) {
  static constexpr char kHex[] = "0123456789abcdef";
  const std::uint64_t a = SubSeed(seed, key, 1);
  const std::uint64_t b = SubSeed(seed, key, 2);
  std::string token(32, '0');
  for (int i = 0; i < 16; ++i) {
    token[i] = kHex[(a >> (60 - 4 * i)) & 0xf];
    token[16 + i] = kHex[(b >> (60 - 4 * i)) & 0xf];
  }
  return token;
}

}  // namespace bev::synth
