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
  return interpolateInLogN(kTable, static_cast<double>(n));
}

}  // namespace osteoscale
