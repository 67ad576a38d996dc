// Seeded random streams of the synthetic renderer: every draw comes from a std::mt19937_64
// seeded by a hash of (options seed, split, index, stream), so a pair is a pure function of
// its coordinates and renders identically in any thread and order.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>

namespace srpose::synthetic {

// Independent streams derived from one (seed, split, index).
enum class Stream : uint64_t { kTextures = 1, kScene = 2, kPair = 3, kPhotometric = 4 };

// SplitMix64 finaliser: a well-mixed 64-bit hash of x.
uint64_t Mix64(uint64_t x);
// Stable id of a split name (train 0, val 1, test 2, others hashed).
uint64_t SplitId(const std::string& split);
// Seed of one stream: hash of (seed, split, index, stream).
uint64_t StreamSeed(uint64_t seed, const std::string& split, uint64_t index, Stream stream);

// Thin helpers over std::mt19937_64 (uniform, log-uniform, directions).
class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  double Uniform(double lo, double hi);
  double Uniform(const Eigen::Vector2d& range) { return Uniform(range[0], range[1]); }
  int Int(int lo, int hi);  // inclusive
  bool Chance(double p) { return Uniform(0, 1) < p; }
  double LogUniform(double lo, double hi);
  double Normal(double mean, double sigma);
  Eigen::Vector3d UnitVector();      // uniform on the sphere
  Eigen::Vector3d InBall(double r);  // uniform in the ball of radius r
  std::mt19937_64& engine() { return engine_; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace srpose::synthetic
