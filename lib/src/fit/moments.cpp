// The one pass over the data: the weighted, centred moments of eqs. (30)-(32)
// (docs/math.md, "Moments").

#include "osteoscale/fit/fit.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <tuple>

namespace osteoscale {

namespace {

/// True when no landmark is skipped: every weight is > 0 and its square does not underflow.
/// The usual case; its pass over the weights is cheap beside the test it saves per landmark.
bool everyWeightCounts(const Eigen::VectorXd& weights) {
  bool counts = true;
  for (Eigen::Index i = 0; i < weights.size(); ++i) counts &= weights(i) > 0.0 && weights(i) * weights(i) > 0.0;
  return counts;
}

/// The 28 running sums about the landmark @p first. kSkipZero tests each landmark's weight;
/// the loop without the test is the faster one (docs/performance.md, "The fit"). Both add
/// the same products in the same order, so their sums agree to the bit.
template <bool kSkipZero>
CentredMoments accumulate(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                          const Eigen::VectorXd& weights, Eigen::Index first) {
  const Eigen::Index n = source.cols();
  CentredMoments m;
  // Every sum is taken about the first landmark with w > 0 rather than the frame's
  // origin: the products are then of the spread, and coordinates 1e6 mm away lose
  // nothing (docs/math.md, "Precision far from the origin").
  const Eigen::Vector3d ox = source.col(first);
  const Eigen::Vector3d oy = target.col(first);
  // Plain scalars, so that the compiler keeps the 28 running sums in registers.
  double total = 0.0, sx[3] = {0, 0, 0}, sy[3] = {0, 0, 0};
  double syx[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, sxx[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}},
         syy[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  const double* xs = source.data();
  const double* ys = target.data();
  Eigen::Index count = kSkipZero ? 0 : n - first;  // a local: counted in the result, it was a store and a load per landmark
  for (Eigen::Index i = first; i < n; ++i) {
    const double w2 = weights(i) * weights(i);
    if constexpr (kSkipZero) {
      if (w2 == 0.0) continue;  // a missing landmark: its coordinates may even be NaN
      ++count;
    }
    const double dx[3] = {xs[3 * i] - ox(0), xs[3 * i + 1] - ox(1), xs[3 * i + 2] - ox(2)};
    const double dy[3] = {ys[3 * i] - oy(0), ys[3 * i + 1] - oy(1), ys[3 * i + 2] - oy(2)};
    total += w2;
    for (int r = 0; r < 3; ++r) {
      sx[r] += w2 * dx[r];
      sy[r] += w2 * dy[r];
      for (int c = 0; c < 3; ++c) {
        syx[r][c] += w2 * dy[r] * dx[c];
        if (c >= r) sxx[r][c] += w2 * dx[r] * dx[c], syy[r][c] += w2 * dy[r] * dy[c];
      }
    }
  }
  // Means (eqs. 30, 31) and the centred second moments (eq. 32 centred as eq. 19):
  // sum w^2 (y - ybar)(x - xbar)^T / W = S_yx / W - ybar' xbar'^T about the shifted origin.
  const Eigen::Vector3d mx(sx[0] / total, sx[1] / total, sx[2] / total);
  const Eigen::Vector3d my(sy[0] / total, sy[1] / total, sy[2] / total);
  m.count = count;
  m.total_weight = total;
  m.source_mean = ox + mx;
  m.target_mean = oy + my;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      m.cross_dispersion(r, c) = syx[r][c] / total - my(r) * mx(c);
      const int lo = std::min(r, c), hi = std::max(r, c);  // the scatters' upper triangles
      m.source_scatter(r, c) = sxx[lo][hi] / total - mx(r) * mx(c);
      m.target_scatter(r, c) = syy[lo][hi] / total - my(r) * my(c);
    }
  }
  return m;
}

/// computeMoments(), told whether every weight counts (everyWeightCounts()).
CentredMoments momentsOf(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                         const Eigen::VectorXd& weights, bool every_weight_counts) {
  if (every_weight_counts) return source.cols() == 0 ? CentredMoments{} : accumulate<false>(source, target, weights, 0);
  const Eigen::Index n = source.cols();
  Eigen::Index first = 0;
  while (first < n && weights(first) == 0.0) ++first;
  return first == n ? CentredMoments{} : accumulate<true>(source, target, weights, first);
}

bool allFinite(const CentredMoments& m) {
  return std::isfinite(m.total_weight) && m.source_mean.allFinite() && m.target_mean.allFinite() &&
         m.cross_dispersion.allFinite() && m.source_scatter.allFinite() && m.target_scatter.allFinite();
}

}  // namespace

CentredMoments computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights) {
  return momentsOf(source, target, weights, everyWeightCounts(weights));
}

CentredMoments computeCheckedMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                     const Eigen::VectorXd& weights, const std::vector<std::string>& names) {
  validateFitSizes(source, target, weights, names);
  const bool every_weight_counts = everyWeightCounts(weights);
  const CentredMoments moments = momentsOf(source, target, weights, every_weight_counts);
  const Eigen::Index positive = every_weight_counts ? moments.count : (weights.array() > 0.0).count();
  if (moments.count < positive && (weights.array() == weights.array()).all()) {
    throw InvalidArgumentError(fmt::format(
        "{} weight(s) are > 0 but so small that their squares underflow to 0 (smallest {:.3g}); rescale the "
        "weights, only their ratios matter",
        positive - moments.count, (weights.array() > 0.0).select(weights.array(), 1.0).minCoeff()));
  }
  // A non-finite coordinate (w > 0) or weight makes the sums non-finite; only then is the
  // data searched for the landmark to name. Negative weights are looked for directly.
  if (!allFinite(moments) || !(every_weight_counts || weights.size() == 0 || weights.minCoeff() >= 0.0)) {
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
  for (const auto& [frame, points, mean, scatter] :
       {std::tuple{"source", &source, moments.source_mean, moments.source_scatter.trace()},
        std::tuple{"target", &target, moments.target_mean, moments.target_scatter.trace()}}) {
    double spread = 0.0;
    for (Eigen::Index i = 0; scatter == 0.0 && i < points->cols(); ++i) {
      if (weights(i) != 0.0) spread = std::max(spread, (points->col(i) - mean).cwiseAbs().maxCoeff());
    }
    if (spread > 0.0) {
      throw InvalidArgumentError(fmt::format(
          "the {} points differ by at most {:.3g} mm, too little to square in double precision (the spread "
          "underflows to 0); check the units",
          frame, 2.0 * spread));
    }
  }
  return moments;
}

}  // namespace osteoscale
