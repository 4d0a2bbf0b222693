#include "osteoscale/fit.h"

#include "sum_kernels.h"

namespace osteoscale {

CentredMoments computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights) {
  CentredMoments m;
  const Eigen::Index n = source.cols();
  Eigen::Index first = 0;
  while (first < n && weights(first) == 0.0) ++first;
  if (first == n) return m;

  // One pass over the data: every sum about the origin (x0, y0) = the first landmark
  // with w > 0, so the products are of the spread and not of the distance from the
  // frame's origin (1e6 mm away loses nothing).
  const double* origin_x = source.data() + 3 * first;
  const double* origin_y = target.data() + 3 * first;
  const double x0 = origin_x[0], x1 = origin_x[1], x2 = origin_x[2];
  const double y0 = origin_y[0], y1 = origin_y[1], y2 = origin_y[2];
  detail::ShiftedSums sums;
  detail::accumulateShiftedSums()(origin_x, origin_y, weights.data() + first, n - first, origin_x, origin_y, sums);
  const double total = sums.total;
  const double sx0 = sums.sx[0], sx1 = sums.sx[1], sx2 = sums.sx[2];
  const double sy0 = sums.sy[0], sy1 = sums.sy[1], sy2 = sums.sy[2];
  const double c00 = sums.yx[0], c01 = sums.yx[1], c02 = sums.yx[2], c10 = sums.yx[3], c11 = sums.yx[4],
               c12 = sums.yx[5], c20 = sums.yx[6], c21 = sums.yx[7], c22 = sums.yx[8];
  const double a00 = sums.xx[0], a01 = sums.xx[1], a02 = sums.xx[2], a11 = sums.xx[3], a12 = sums.xx[4],
               a22 = sums.xx[5];
  const double b00 = sums.yy[0], b01 = sums.yy[1], b02 = sums.yy[2], b11 = sums.yy[3], b12 = sums.yy[4],
               b22 = sums.yy[5];
  const Eigen::Index count = sums.count;

  // Means (eqs. 30, 31) about the shifted origin, then the centred second moments
  // (eq. 32 centred as eq. 19): sum w^2 (y - ybar)(x - xbar)^T / W = S_yx / W - ybar' xbar'^T.
  m.count = count;
  m.total_weight = total;
  const double inv = 1.0 / total;
  const double mx0 = sx0 * inv, mx1 = sx1 * inv, mx2 = sx2 * inv;
  const double my0 = sy0 * inv, my1 = sy1 * inv, my2 = sy2 * inv;
  m.source_mean = Eigen::Vector3d(x0 + mx0, x1 + mx1, x2 + mx2);
  m.target_mean = Eigen::Vector3d(y0 + my0, y1 + my1, y2 + my2);
  // Entry by entry, straight from the registers (a comma-initialised temporary read back
  // as packed loads stalls store forwarding, which costs more than the whole loop at n = 6).
  const auto centred = [inv](double sum, double a, double b) { return sum * inv - a * b; };
  Eigen::Matrix3d& C = m.cross_dispersion;
  C(0, 0) = centred(c00, my0, mx0), C(0, 1) = centred(c01, my0, mx1), C(0, 2) = centred(c02, my0, mx2);
  C(1, 0) = centred(c10, my1, mx0), C(1, 1) = centred(c11, my1, mx1), C(1, 2) = centred(c12, my1, mx2);
  C(2, 0) = centred(c20, my2, mx0), C(2, 1) = centred(c21, my2, mx1), C(2, 2) = centred(c22, my2, mx2);
  Eigen::Matrix3d& A = m.source_scatter;
  A(0, 0) = centred(a00, mx0, mx0), A(1, 1) = centred(a11, mx1, mx1), A(2, 2) = centred(a22, mx2, mx2);
  A(0, 1) = A(1, 0) = centred(a01, mx0, mx1);
  A(0, 2) = A(2, 0) = centred(a02, mx0, mx2);
  A(1, 2) = A(2, 1) = centred(a12, mx1, mx2);
  Eigen::Matrix3d& B = m.target_scatter;
  B(0, 0) = centred(b00, my0, my0), B(1, 1) = centred(b11, my1, my1), B(2, 2) = centred(b22, my2, my2);
  B(0, 1) = B(1, 0) = centred(b01, my0, my1);
  B(0, 2) = B(2, 0) = centred(b02, my0, my2);
  B(1, 2) = B(2, 1) = centred(b12, my1, my2);
  return m;
}

}  // namespace osteoscale
