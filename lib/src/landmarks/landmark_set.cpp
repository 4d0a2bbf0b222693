#include "osteoscale/landmarks.h"

#include <random>

namespace osteoscale {

const Landmark* LandmarkSet::find(std::string_view name) const {
  for (const Landmark& landmark : landmarks) {
    if (landmark.name == name) return &landmark;
  }
  return nullptr;
}

bool expectedOnSurface(const Landmark& landmark) {
  for (const auto& [key, value] : landmark.extra) {
    if (key == "on_surface") return value != "no";
  }
  return true;
}

LandmarkSet addNoise(const LandmarkSet& set, double sigma, std::uint64_t seed) {
  LandmarkSet noisy = set;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, sigma);
  for (Landmark& landmark : noisy.landmarks) {
    if (!landmark.position.allFinite()) continue;
    for (int k = 0; k < 3; ++k) landmark.position(k) += normal(rng);
  }
  return noisy;
}

}  // namespace osteoscale
