#pragma once
// Data the benchmarks make for themselves: tables and meshes at the sizes users meet.

#include <fmt/format.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <random>
#include <string>
#include <vector>

namespace bench {

/// A landmark CSV of @p n rows named lm<i>, in shuffled order, the points under a known
/// similarity when @p mapped, with Gaussian noise of @p noise_mm a coordinate.
inline std::string landmarkTable(std::size_t n, bool mapped, std::uint64_t seed, double noise_mm = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> coordinate(-100.0, 100.0);
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  std::string text = "name,x,y,z\n";
  text.reserve(48 * n);
  for (const std::size_t i : order) {
    std::mt19937_64 point(i);  // the same point for row i in both tables
    const double x = coordinate(point), y = coordinate(point), z = coordinate(point);
    if (mapped) {
      std::normal_distribution<double> noise(0.0, noise_mm > 0.0 ? noise_mm : 1.0);
      const double k = noise_mm > 0.0 ? 1.0 : 0.0;
      fmt::format_to(std::back_inserter(text), "lm{},{:.6f},{:.6f},{:.6f}\n", i, 1.1 * y + 5 + k * noise(point),
                     -1.1 * x + k * noise(point), 1.1 * z - 3 + k * noise(point));
    } else {
      fmt::format_to(std::back_inserter(text), "lm{},{:.6f},{:.6f},{:.6f}\n", i, x, y, z);
    }
  }
  return text;
}

}  // namespace bench
