// Evaluating the surface error model at a point (map_error.h; docs/math.md,
// "The error of the map at a mapped point").

#include "osteoscale/fit/map_error.h"

#include <cmath>
#include <limits>

namespace osteoscale {

namespace {

Eigen::Vector3d fieldAt(const Eigen::Matrix<double, 3, 4>& field, const Eigen::Vector3d& offset) {
  return field.leftCols<3>() * offset + field.col(3);
}

}  // namespace

MapError SurfaceErrorModel::errorAt(const Eigen::Vector3d& x) const {
  MapError error;
  if (empty()) {
    error.value = std::numeric_limits<double>::quiet_NaN();
    return error;
  }
  const Eigen::VectorXd d2 = (samples.colwise() - x).colwise().squaredNorm();
  const double d2_min = d2.minCoeff();
  // Weights relative to the nearest sample's, so that a point far off the surface still
  // gets its nearest surface's disagreement instead of 0 / 0.
  double weight_sum = 0.0, local_sum = 0.0;
  for (Eigen::Index i = 0; i < samples.cols(); ++i) {
    if (!std::isfinite(local2(i))) continue;
    const double w = std::exp(-(d2(i) - d2_min) / (2.0 * kernel * kernel));
    weight_sum += w;
    local_sum += w * local2(i);
  }
  double local = weight_sum > 0.0 ? local_sum / weight_sum : 0.0;
  error.surface_distance = std::sqrt(d2_min);
  const double reach = 2.0 * kernel;
  if (error.surface_distance > reach) {
    error.extrapolated = true;
    local *= (error.surface_distance / reach) * (error.surface_distance / reach);
  }
  const Eigen::Vector3d offset = x - origin;
  const Eigen::Vector3d u = fieldAt(field, offset);
  double spread2 = 0.0;
  if (jackknife.size() > 1) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> refits;
    for (const auto& refit : jackknife) refits.push_back(fieldAt(refit, offset)), mean += refits.back();
    mean /= static_cast<double>(refits.size());
    for (const Eigen::Vector3d& r : refits) spread2 += (r - mean).squaredNorm();
    spread2 *= static_cast<double>(refits.size() - 1) / static_cast<double>(refits.size());  // the jackknife's variance
  }
  error.value = std::sqrt(u.squaredNorm() + spread2 + local);
  return error;
}

}  // namespace osteoscale
