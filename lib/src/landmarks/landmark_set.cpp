#include "osteoscale/landmarks/landmarks.h"

#include "osteoscale/core/error.h"

#include "csv_fields.h"

#include <fmt/format.h>

#include <cmath>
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

LandmarkSet landmarksFromArrays(const std::vector<std::string>& names, const Eigen::Matrix3Xd& positions,
                                const std::vector<double>& weights, const std::string& origin) {
  const auto n = static_cast<std::size_t>(positions.cols());
  if (names.size() != n || (!weights.empty() && weights.size() != n)) {
    throw InvalidArgumentError(fmt::format("{}: {} points, {} names and {} weights; give one of each per landmark",
                                           origin, n, names.size(), weights.empty() ? n : weights.size()));
  }
  LandmarkSet set;
  set.origin = origin;
  landmarks_detail::UniqueNames unique;
  for (std::size_t i = 0; i < n; ++i) {
    Landmark landmark;
    landmark.name = names[i];
    landmark.position = positions.col(static_cast<Eigen::Index>(i));
    landmark.weight = weights.empty() ? 1.0 : weights[i];
    if (!std::isfinite(landmark.weight) || landmark.weight < 0.0) {
      throw ParseError(origin, i + 1, fmt::format("landmark '{}': weight {} must be finite and >= 0 (0 marks a missing "
                                                  "landmark)",
                                                  text::printable(landmark.name), landmark.weight));
    }
    for (int axis = 0; axis < 3; ++axis) {
      if (!std::isfinite(landmark.position(axis)) && landmark.weight > 0.0) {
        throw ParseError(origin, i + 1, fmt::format("landmark '{}': {} is not finite: '{}'", text::printable(landmark.name),
                                                    static_cast<char>('x' + axis), landmark.position(axis)));
      }
    }
    landmarks_detail::appendUnique(set, std::move(landmark), origin, i + 1, unique);
  }
  unique.check(set, origin);
  return set;
}

}  // namespace osteoscale
