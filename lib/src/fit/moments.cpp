// The one pass over the data: the weighted, centred moments of eqs. (30)-(32)
// (docs/math.md, "Moments").

#include "osteoscale/fit.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <tuple>

namespace osteoscale {

CentredMoments computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights) {
  const Eigen::Index n = source.cols();
  Eigen::Index first = 0;
  while (first < n && weights(first) == 0.0) ++first;
  CentredMoments m;
  if (first == n) return m;

  // Every sum is taken about the first landmark with w > 0 rather than the frame's
  // origin: the products are then of the spread, and coordinates 1e6 mm away lose
  // nothing (docs/math.md, "Precision far from the origin").
  const Eigen::Vector3d ox = source.col(first);
  const Eigen::Vector3d oy = target.col(first);
  double total = 0.0;
  Eigen::Vector3d sx = Eigen::Vector3d::Zero(), sy = Eigen::Vector3d::Zero();
  Eigen::Matrix3d syx = Eigen::Matrix3d::Zero(), sxx = Eigen::Matrix3d::Zero(), syy = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = first; i < n; ++i) {
    const double w2 = weights(i) * weights(i);
    if (w2 == 0.0) continue;  // a missing landmark: its coordinates may even be NaN
    ++m.count;
    const Eigen::Vector3d dx = source.col(i) - ox;
    const Eigen::Vector3d dy = target.col(i) - oy;
    total += w2;
    sx += w2 * dx;
    sy += w2 * dy;
    syx.noalias() += (w2 * dy) * dx.transpose();
    sxx.noalias() += (w2 * dx) * dx.transpose();
    syy.noalias() += (w2 * dy) * dy.transpose();
  }
  // Means (eqs. 30, 31) and the centred second moments (eq. 32 centred as eq. 19):
  // sum w^2 (y - ybar)(x - xbar)^T / W = S_yx / W - ybar' xbar'^T about the shifted origin.
  const Eigen::Vector3d mx = sx / total, my = sy / total;
  m.total_weight = total;
  m.source_mean = ox + mx;
  m.target_mean = oy + my;
  m.cross_dispersion = syx / total - my * mx.transpose();
  m.source_scatter = sxx / total - mx * mx.transpose();
  m.target_scatter = syy / total - my * my.transpose();
  return m;
}

namespace {

/// The first landmark with w > 0, about which the sums are taken.
Eigen::Vector3d momentsOrigin(const Eigen::Matrix3Xd& points, const Eigen::VectorXd& weights) {
  Eigen::Index first = 0;
  while (first < weights.size() && weights(first) == 0.0) ++first;
  return points.col(first);
}

bool allFinite(const CentredMoments& m) {
  return std::isfinite(m.total_weight) && m.source_mean.allFinite() && m.target_mean.allFinite() &&
         m.cross_dispersion.allFinite() && m.source_scatter.allFinite() && m.target_scatter.allFinite();
}

}  // namespace

CentredMoments computeCheckedMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                     const Eigen::VectorXd& weights, const std::vector<std::string>& names) {
  validateFitSizes(source, target, weights, names);
  const CentredMoments moments = computeMoments(source, target, weights);
  const Eigen::Index positive = (weights.array() > 0.0).count();
  if (moments.count < positive && (weights.array() == weights.array()).all()) {
    throw InvalidArgumentError(fmt::format(
        "{} weight(s) are > 0 but so small that their squares underflow to 0 (smallest {:.3g}); rescale the "
        "weights, only their ratios matter",
        positive - moments.count, (weights.array() > 0.0).select(weights.array(), 1.0).minCoeff()));
  }
  // A non-finite coordinate (w > 0) or weight makes the sums non-finite; only then is the
  // data searched for the landmark to name. Negative weights are looked for directly.
  if (!allFinite(moments) || !(weights.size() == 0 || weights.minCoeff() >= 0.0)) {
    validateFitInputs(source, target, weights, names);
    const double heaviest = weights.cwiseAbs().maxCoeff();
    const double largest = std::max(source.cwiseAbs().maxCoeff(), target.cwiseAbs().maxCoeff());
    // Coordinates that can be squared (even 1e150 mm) leave the weights to blame.
    if (!std::isfinite(heaviest * heaviest) || std::isfinite(4.0 * largest * largest)) {
      throw InvalidArgumentError(fmt::format(
          "the fit's sums overflow: weights up to {:.3g} cannot be squared in double precision; rescale the weights "
          "(only their ratios matter)",
          heaviest));
    }
    throw InvalidArgumentError(fmt::format(
        "the fit's sums overflow: coordinates up to {:.3g} mm (source) and {:.3g} mm (target) are too large to "
        "square in double precision; check the units",
        source.cwiseAbs().maxCoeff(), target.cwiseAbs().maxCoeff()));
  }
  // A spread that underflows to 0 although the points differ is not a coincidence.
  for (const auto& [frame, points, scatter] :
       {std::tuple<const char*, const Eigen::Matrix3Xd*, double>{"source", &source, moments.source_scatter.trace()},
        std::tuple<const char*, const Eigen::Matrix3Xd*, double>{"target", &target, moments.target_scatter.trace()}}) {
    if (scatter != 0.0 || moments.count == 0) continue;
    double spread = 0.0;
    for (Eigen::Index i = 0; i < points->cols(); ++i) {
      if (weights(i) != 0.0) spread = std::max(spread, (points->col(i) - momentsOrigin(*points, weights)).cwiseAbs().maxCoeff());
    }
    if (spread > 0.0) {
      throw InvalidArgumentError(fmt::format(
          "the {} points differ by at most {:.3g} mm, too little to square in double precision (the spread "
          "underflows to 0); check the units",
          frame, spread));
    }
  }
  return moments;
}

}  // namespace osteoscale
