#pragma once
// A number in a report table's cell, shared by the study and cross-validation reports.

#include <fmt/format.h>

#include <cmath>
#include <string>

namespace osteoscale::report_detail {

/// Fixed @p decimals, or "–" where the value is undefined.
inline std::string tableCell(double value, int decimals) {
  return std::isfinite(value) ? fmt::format("{:.{}f}", value, decimals) : "–";
}

}  // namespace osteoscale::report_detail
