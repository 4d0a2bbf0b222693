#include "osteoscale/error.h"
#include "osteoscale/landmarks.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <functional>
#include <string_view>
#include <utility>
#include <vector>


namespace osteoscale {

LandmarkPairs matchLandmarks(const LandmarkSet& source, const LandmarkSet& target) {
  LandmarkPairs pairs;
  std::vector<const Landmark*> matched_source;
  std::vector<const Landmark*> matched_target;
  // Names are matched through their sorted hashes: linear after two sorts of integers,
  // and cache-friendly, so 10^6 rows a side take a fraction of a second (bench/).
  const auto keyed = [](const LandmarkSet& set) {
    std::vector<std::pair<std::size_t, std::size_t>> keys(set.landmarks.size());  // hash, index
    for (std::size_t i = 0; i < keys.size(); ++i) keys[i] = {std::hash<std::string_view>{}(set.landmarks[i].name), i};
    std::sort(keys.begin(), keys.end());
    return keys;
  };
  const auto source_keys = keyed(source), target_keys = keyed(target);
  constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::vector<std::size_t> partner(source.landmarks.size(), kNone);
  std::vector<bool> target_matched(target.landmarks.size(), false);
  for (std::size_t i = 0, j = 0; i < source_keys.size() && j < target_keys.size();) {
    if (source_keys[i].first < target_keys[j].first) {
      ++i;
    } else if (target_keys[j].first < source_keys[i].first) {
      ++j;
    } else {
      // Equal hashes: look through the target's run for the same name (a collision is rare).
      const std::size_t hash = source_keys[i].first;
      for (std::size_t k = j; k < target_keys.size() && target_keys[k].first == hash; ++k) {
        const std::size_t t = target_keys[k].second;
        if (!target_matched[t] && target.landmarks[t].name == source.landmarks[source_keys[i].second].name) {
          partner[source_keys[i].second] = t;
          target_matched[t] = true;
          break;
        }
      }
      ++i;
    }
  }
  matched_source.reserve(source.landmarks.size());
  matched_target.reserve(source.landmarks.size());
  for (std::size_t i = 0; i < source.landmarks.size(); ++i) {
    if (partner[i] == kNone) {
      pairs.source_only.push_back(source.landmarks[i].name);
      continue;
    }
    matched_source.push_back(&source.landmarks[i]);
    matched_target.push_back(&target.landmarks[partner[i]]);
  }
  for (std::size_t i = 0; i < target.landmarks.size(); ++i) {
    if (!target_matched[i]) pairs.target_only.push_back(target.landmarks[i].name);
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
