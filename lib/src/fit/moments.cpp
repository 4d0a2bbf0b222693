#include "osteoscale/fit.h"

#include "moments_internal.h"
#include "sum_kernels.h"

namespace osteoscale {

void detail::computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                            const Eigen::VectorXd& weights, MomentPassFacts& facts, CentredMoments& m) {
  facts = {};
  const Eigen::Index n = source.cols();
  Eigen::Index first = 0;
  while (first < n && weights(first) == 0.0) ++first;
  if (first == n) {  // also when all are -0: nothing negative to report
    m = CentredMoments();
    return;
  }

  // One pass over the data: every sum about the origin (x0, y0) = the first landmark
  // with w > 0, so the products are of the spread and not of the distance from the
  // frame's origin (1e6 mm away loses nothing).
  const double* origin_x = source.data() + 3 * first;
  const double* origin_y = target.data() + 3 * first;
  detail::ShiftedSums sums;
  detail::accumulateShiftedSums()(origin_x, origin_y, weights.data() + first, n - first, origin_x, origin_y, sums);
  facts.negative_sign_seen = sums.negative_sign_seen;
  // Zero weights before the first landmark do not count: equal means equal over w > 0
  // only when there are none.
  facts.equal_weights = sums.equal_weights && first == 0;

  // Means (eqs. 30, 31) about the shifted origin, then the centred second moments
  // (eq. 32 centred as eq. 19): sum w^2 (y - ybar)(x - xbar)^T / W = S_yx / W - ybar' xbar'^T.
  // In locals first: written straight into @p m, every store could alias the origin's
  // coordinates, and the compiler checked for that at run time. Entry by entry (a
  // comma-initialised temporary read back as packed loads stalls store forwarding).
  const double ox[3] = {origin_x[0], origin_x[1], origin_x[2]};
  const double oy[3] = {origin_y[0], origin_y[1], origin_y[2]};
  const double inv = 1.0 / sums.total;
  double mx[3], my[3];
  for (int k = 0; k < 3; ++k) mx[k] = sums.sx[k] * inv, my[k] = sums.sy[k] * inv;
  m.count = sums.count;
  m.total_weight = sums.total;
  for (int k = 0; k < 3; ++k) m.source_mean(k) = ox[k] + mx[k], m.target_mean(k) = oy[k] + my[k];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m.cross_dispersion(r, c) = sums.yx[3 * r + c] * inv - my[r] * mx[c];
  }
  // The scatters' upper triangles, in ShiftedSums' order 00, 01, 02, 11, 12, 22.
  static constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
  for (int k = 0; k < 6; ++k) {
    const int r = kRow[k], c = kCol[k];
    m.source_scatter(r, c) = m.source_scatter(c, r) = sums.xx[k] * inv - mx[r] * mx[c];
    m.target_scatter(r, c) = m.target_scatter(c, r) = sums.yy[k] * inv - my[r] * my[c];
  }
}

CentredMoments computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights) {
  detail::MomentPassFacts facts;
  CentredMoments moments;
  detail::computeMoments(source, target, weights, facts, moments);
  return moments;
}

}  // namespace osteoscale
