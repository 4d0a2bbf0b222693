// The outlier rule's thresholds (statistics.h): measured by simulation, as
// docs/batch.md ("Outliers") gives the command.

#include "osteoscale/core/statistics.h"

#include <array>
#include <cmath>
#include <limits>
#include <utility>

namespace osteoscale {

double outlierThreshold(std::size_t n) {
  if (n < kFewestForOutliers) return std::numeric_limits<double>::quiet_NaN();
  // (n, the 95th percentile of max |x - median| / (1.4826 MAD) over n standard normals),
  // from 20,000 draws (4,000 above 100); interpolated in log n between them.
  static constexpr std::array<std::pair<double, double>, 12> kTable{{{8, 4.96},
                                                                     {10, 4.62},
                                                                     {12, 4.36},
                                                                     {15, 4.28},
                                                                     {20, 3.96},
                                                                     {30, 3.84},
                                                                     {50, 3.77},
                                                                     {100, 3.75},
                                                                     {200, 3.83},
                                                                     {500, 3.92},
                                                                     {1000, 4.10},
                                                                     {2000, 4.21}}};
  const double x = static_cast<double>(n);
  if (x >= kTable.back().first) return kTable.back().second;
  for (std::size_t k = 1; k < kTable.size(); ++k) {
    if (x > kTable[k].first) continue;
    const auto& [n0, t0] = kTable[k - 1];
    const auto& [n1, t1] = kTable[k];
    const double f = std::log(x / n0) / std::log(n1 / n0);
    return t0 + f * (t1 - t0);
  }
  return kTable.back().second;
}

}  // namespace osteoscale
