#include "osteoscale/fit/helical.h"

#include "osteoscale/core/error.h"

#include <Eigen/Geometry>
#include <fmt/format.h>

#include <cmath>

namespace osteoscale {

Eigen::Vector3d helicalVector(const Eigen::Matrix3d& rotation) {
  const double det = rotation.determinant();
  if (!(std::abs(det - 1.0) < 1e-6)) {
    throw InvalidArgumentError(fmt::format("helical angles need a proper rotation, but det R = {:.9g}", det));
  }
  const Eigen::Matrix3d& R = rotation;
  // axial = sin(theta) n, from the antisymmetric part (Woltring 1991).
  const Eigen::Vector3d axial = 0.5 * Eigen::Vector3d(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double sin_theta = axial.norm();
  const double cos_theta = 0.5 * (R.trace() - 1.0);
  const double theta = std::atan2(sin_theta, cos_theta);

  if (theta < 0.5 * M_PI) {
    // theta / sin(theta) is well conditioned here; use its series where sin(theta) -> 0.
    const double factor = sin_theta < 1e-6 ? 1.0 + theta * theta / 6.0 : theta / sin_theta;
    return factor * axial;
  }
  // Near pi the axial part vanishes; (1 - cos theta) n n^T is well conditioned instead.
  const Eigen::Matrix3d outer = (0.5 * (R + R.transpose()) - cos_theta * Eigen::Matrix3d::Identity()) /
                                (1.0 - cos_theta);
  Eigen::Index k = 0;
  outer.diagonal().maxCoeff(&k);
  Eigen::Vector3d axis = outer.col(k) / std::sqrt(outer(k, k));
  axis.normalize();
  // The symmetric part fixes n only up to sign; the antisymmetric part, however small, fixes it.
  if (axis.dot(axial) < 0.0) axis = -axis;
  return theta * axis;
}

Eigen::Vector3d helicalVector(const Eigen::Quaterniond& q) {
  const double norm2 = q.squaredNorm();
  if (!(norm2 > 0.0) || !std::isfinite(norm2)) {
    throw InvalidArgumentError(fmt::format("helical angles need a rotation, but the quaternion is ({}, {}, {}, {})",
                                           q.w(), q.x(), q.y(), q.z()));
  }
  // q = |q| (cos(theta/2), sin(theta/2) n); with w >= 0, theta/2 lies in [0, pi/2].
  const Eigen::Vector3d v = q.w() < 0.0 ? Eigen::Vector3d(-q.vec()) : Eigen::Vector3d(q.vec());
  const double sin_half = v.norm();  // times |q|, as is |w|: atan2 needs no normalisation
  if (sin_half == 0.0) return Eigen::Vector3d::Zero();
  // theta n = 2 atan2(|v|, |w|) v / |v|; atan2 keeps full relative precision for small |v|.
  return (2.0 * std::atan2(sin_half, std::abs(q.w())) / sin_half) * v;
}

Eigen::Matrix3d rotationFromHelical(const Eigen::Vector3d& theta_n) {
  const double theta = theta_n.norm();
  if (theta == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(theta, theta_n / theta).toRotationMatrix();
}

}  // namespace osteoscale
