#include "osteoscale/error.h"
#include "osteoscale/landmarks.h"

#include <fmt/format.h>
#include <fmt/ranges.h>


namespace osteoscale {

LandmarkPairs matchLandmarks(const LandmarkSet& source, const LandmarkSet& target) {
  LandmarkPairs pairs;
  std::vector<const Landmark*> matched_source;
  std::vector<const Landmark*> matched_target;
  for (const Landmark& landmark : source.landmarks) {
    const Landmark* partner = target.find(landmark.name);
    if (partner == nullptr) {
      pairs.source_only.push_back(landmark.name);
      continue;
    }
    matched_source.push_back(&landmark);
    matched_target.push_back(partner);
  }
  for (const Landmark& landmark : target.landmarks) {
    if (source.find(landmark.name) == nullptr) pairs.target_only.push_back(landmark.name);
  }

  const auto n = static_cast<Eigen::Index>(matched_source.size());
  if (n < 3) {
    throw InvalidArgumentError(fmt::format(
        "only {} landmark name(s) are common to '{}' and '{}' (a fit needs 3); only in the source: [{}]; "
        "only in the target: [{}]",
        n, source.origin, target.origin, fmt::join(pairs.source_only, ", "), fmt::join(pairs.target_only, ", ")));
  }
  pairs.names.reserve(matched_source.size());
  pairs.source.resize(3, n);
  pairs.target.resize(3, n);
  pairs.weights.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Landmark& s = *matched_source[static_cast<std::size_t>(i)];
    const Landmark& t = *matched_target[static_cast<std::size_t>(i)];
    pairs.names.push_back(s.name);
    pairs.source.col(i) = s.position;
    pairs.target.col(i) = t.position;
    pairs.weights(i) = s.weight * t.weight;
  }
  return pairs;
}

}  // namespace osteoscale
