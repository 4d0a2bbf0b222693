#include "osteoscale/error_prediction.h"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <limits>

namespace osteoscale {

FiducialConfiguration FiducialConfiguration::fromSourceMoments(const CentredMoments& moments) {
  FiducialConfiguration config;
  config.count = moments.count;
  config.centroid = moments.source_mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(moments.source_scatter);
  config.axes = solver.eigenvectors();
  config.variances = solver.eigenvalues().cwiseMax(0.0);
  return config;
}

double FiducialConfiguration::predictTre(const Eigen::Vector3d& point, double fle) const {
  const Eigen::Vector3d offset = axes.transpose() * (point - centroid);  // in principal coordinates
  double ratio_sum = 0.0;
  for (int k = 0; k < 3; ++k) {
    const int i = (k + 1) % 3;
    const int j = (k + 2) % 3;
    // Squared distances from axis k: of the target, d_k^2; mean of the fiducials, f_k^2.
    const double d2 = offset(i) * offset(i) + offset(j) * offset(j);
    const double f2 = variances(i) + variances(j);
    ratio_sum += f2 > 0.0 ? d2 / f2 : std::numeric_limits<double>::infinity();
  }
  return std::sqrt(fle * fle / static_cast<double>(count) * (1.0 + ratio_sum / 3.0));
}

double estimateFle(double fre, Eigen::Index n, FitMode mode) {
  const double parameters = mode == FitMode::Rigid ? 6.0 : 7.0;
  const double factor = 1.0 - parameters / (3.0 * static_cast<double>(n));
  if (!(factor > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return fre / std::sqrt(factor);
}

}  // namespace osteoscale
