#include "osteoscale/fit.h"

namespace osteoscale {

CentredMoments computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights) {
  CentredMoments m;
  const Eigen::Index n = source.cols();
  // Pass 1: W and the weighted means, eqs. (30) and (31).
  Eigen::Vector3d sum_x = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_y = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w2 = weights(i) * weights(i);
    if (w2 == 0.0) continue;
    ++m.count;
    m.total_weight += w2;
    sum_x += w2 * source.col(i);
    sum_y += w2 * target.col(i);
  }
  if (m.count == 0) return m;
  m.source_mean = sum_x / m.total_weight;
  m.target_mean = sum_y / m.total_weight;
  // Pass 2: centred second moments, eq. (32) with the centring of eq. (19).
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w2 = weights(i) * weights(i);
    if (w2 == 0.0) continue;
    const Eigen::Vector3d dx = source.col(i) - m.source_mean;
    const Eigen::Vector3d dy = target.col(i) - m.target_mean;
    m.cross_dispersion.noalias() += w2 * dy * dx.transpose();
    m.source_scatter.noalias() += w2 * dx * dx.transpose();
    m.target_scatter.noalias() += w2 * dy * dy.transpose();
  }
  m.cross_dispersion /= m.total_weight;
  m.source_scatter /= m.total_weight;
  m.target_scatter /= m.total_weight;
  return m;
}

}  // namespace osteoscale
