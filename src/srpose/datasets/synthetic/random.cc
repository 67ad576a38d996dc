#include "srpose/datasets/synthetic/random.h"

#include <cmath>

namespace srpose::synthetic {

uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

uint64_t SplitId(const std::string& split) {
  if (split == "train") return 0;
  if (split == "val") return 1;
  if (split == "test") return 2;
  uint64_t h = 1469598103934665603ULL;  // FNV-1a
  for (unsigned char c : split) h = (h ^ c) * 1099511628211ULL;
  return h;
}

uint64_t StreamSeed(uint64_t seed, const std::string& split, uint64_t index, Stream stream) {
  uint64_t h = Mix64(seed);
  h = Mix64(h ^ SplitId(split));
  h = Mix64(h ^ index);
  return Mix64(h ^ static_cast<uint64_t>(stream));
}

double Rng::Uniform(double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(engine_);
}

int Rng::Int(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(engine_); }

double Rng::LogUniform(double lo, double hi) {
  return std::exp(Uniform(std::log(lo), std::log(hi)));
}

double Rng::Normal(double mean, double sigma) {
  return std::normal_distribution<double>(mean, sigma)(engine_);
}

Eigen::Vector3d Rng::UnitVector() {
  const double z = Uniform(-1, 1);
  const double phi = Uniform(0, 2 * M_PI);
  const double r = std::sqrt(std::max(0.0, 1 - z * z));
  return {r * std::cos(phi), r * std::sin(phi), z};
}

Eigen::Vector3d Rng::InBall(double r) { return UnitVector() * r * std::cbrt(Uniform(0, 1)); }

}  // namespace srpose::synthetic
