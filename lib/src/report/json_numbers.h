#pragma once
// JSON helpers shared by the report writers: JSON has no NaN or infinity, so a
// non-finite number is written as null.

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cmath>

namespace osteoscale::report_detail {

inline nlohmann::json number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

inline nlohmann::json vector3(const Eigen::Vector3d& v) { return {number(v.x()), number(v.y()), number(v.z())}; }

inline nlohmann::json matrix3(const Eigen::Matrix3d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({number(m(r, 0)), number(m(r, 1)), number(m(r, 2))});
  return rows;
}

}  // namespace osteoscale::report_detail
