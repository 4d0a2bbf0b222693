#include "osteoscale/core/both_at_once.h"
#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <functional>
#include <limits>
#include <string_view>
#include <utility>
#include <vector>


namespace osteoscale {

namespace {

/// The bounding-box diagonal of the columns with weight > 0, mm.
double extent(const Eigen::Matrix3Xd& points, const Eigen::VectorXd& weights) {
  Eigen::Vector3d low = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d high = -low;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (!(weights(i) > 0.0)) continue;
    low = low.cwiseMin(points.col(i));
    high = high.cwiseMax(points.col(i));
  }
  return (high - low).allFinite() ? (high - low).norm() : 0.0;
}

/// Landmarks of one bone on two people differ in size by far less than 3x; more is a
/// unit mix-up unless the landmarks are wrong (the threshold of docs/units.md).
constexpr double kExtentRatioWarning = 3.0;

void checkExtents(LandmarkPairs& pairs, const LandmarkSet& source, const LandmarkSet& target) {
  const double s = extent(pairs.source, pairs.weights), t = extent(pairs.target, pairs.weights);
  if (!(s > 0.0) || !(t > 0.0)) return;
  const double ratio = t / s;
  if (ratio <= kExtentRatioWarning && ratio >= 1.0 / kExtentRatioWarning) return;
  const std::string mix_up = unitMixUp(ratio);
  const LandmarkSet& small = ratio > 1.0 ? source : target;
  const LandmarkSet& large = ratio > 1.0 ? target : source;
  pairs.warnings.emplace_back(WarningCode::LandmarkUnitsDiffer, fmt::format(
      "the landmarks of '{}' span {:.4g} mm and those of '{}' {:.4g} mm (read as {} and {}), {:.3g} times as much{}: "
      "declare the unit of the file that is wrong (--source-units / --target-units, `units` in a study, or a "
      "`# unit:` line)",
      small.origin, std::min(s, t), large.origin, std::max(s, t), unitName(small.file_unit),
      unitName(large.file_unit), std::max(ratio, 1.0 / ratio),
      mix_up.empty() ? "; the files may not hold the same bone's landmarks"
                     : fmt::format(", as between {}; one file is likely in another unit than it was read in", mix_up)));
}

}  // namespace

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
  checkExtents(pairs, source, target);
  return pairs;
}

LandmarkPairs readLandmarkPairs(const LandmarkFile& source, const LandmarkFile& target) {
  const auto [source_set, target_set] =
      bothAtOnce([&] { return readLandmarks(source.path, source.format, source.declared_unit); },
                 [&] { return readLandmarks(target.path, target.format, target.declared_unit); });
  return matchLandmarks(source_set, target_set);
}

}  // namespace osteoscale
