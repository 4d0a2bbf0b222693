#pragma once
/// @file statistics.h
/// The one median of the library, which every summary, threshold and robust estimate
/// takes, and the outlier rule built on it.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>
#include <vector>

namespace osteoscale {

/// The median of the finite ones of @p values, by selection (O(n)): for an even count the
/// mean of the two middle values. NaN when none is finite. @p values is reordered.
inline double medianInPlace(std::vector<double>& values) {
  const auto end = std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); });
  const auto n = static_cast<std::size_t>(end - values.begin());
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(values.begin(), middle, end);
  // An even count: the other middle value is the largest of the lower half.
  return n % 2 == 1 ? *middle : 0.5 * (*middle + *std::max_element(values.begin(), middle));
}

/// medianInPlace() of a copy.
inline double median(std::vector<double> values) { return medianInPlace(values); }

/// The value at @p n of a table of (n, value) rows in increasing n, linear in log n between
/// rows, and the last row's value beyond it: for thresholds measured by simulation at a
/// few sizes (outlierThreshold(), looFlagRatio() of error_prediction.h).
template <std::size_t Rows>
double interpolateInLogN(const std::array<std::pair<double, double>, Rows>& table, double n) {
  for (std::size_t k = 1; k < Rows; ++k) {
    if (n > table[k].first) continue;
    const auto& [n0, v0] = table[k - 1];
    const auto& [n1, v1] = table[k];
    return v0 + std::log(n / n0) / std::log(n1 / n0) * (v1 - v0);
  }
  return table[Rows - 1].second;
}

/// The fewest values among which an outlier is called at all: below it a median and a MAD
/// say too little (docs/batch.md, "Outliers").
constexpr std::size_t kFewestForOutliers = 8;

/// How many robust standard deviations (MAD x 1.4826) from the median a value of @p n must
/// lie to be called an outlier: the 95th percentile of the largest such distance among n
/// values of one Gaussian, so that a cohort without outliers shows any in one metric in
/// 5 % of cases, at every n (the fixed 3 flags one in 20-45 %; docs/batch.md). NaN below
/// kFewestForOutliers.
double outlierThreshold(std::size_t n);

/// @p N draws of @p distribution from @p engine, the last element drawn first. C++ leaves
/// the order of a call's arguments unspecified: Eigen::Vector3d(d(e), d(e), d(e)) draws z
/// first under GCC and x first under clang, so a seeded simulation gave another answer
/// with another compiler. Every seeded draw of several numbers goes through this, in GCC's
/// order, in which the seeded outputs so far were made.
template <std::size_t N, class Distribution, class Engine>
std::array<double, N> randomDraws(Distribution& distribution, Engine& engine) {
  std::array<double, N> draws{};
  for (std::size_t k = N; k-- > 0;) draws[k] = static_cast<double>(distribution(engine));
  return draws;
}

}  // namespace osteoscale
