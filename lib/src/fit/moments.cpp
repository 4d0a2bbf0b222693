#include "osteoscale/fit.h"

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
  // frame's origin (1e6 mm away loses nothing). Plain scalars in registers; no Eigen
  // temporaries in the loop.
  const double* xs = source.data();
  const double* ys = target.data();
  const double* ws = weights.data();
  const double x0 = xs[3 * first], x1 = xs[3 * first + 1], x2 = xs[3 * first + 2];
  const double y0 = ys[3 * first], y1 = ys[3 * first + 1], y2 = ys[3 * first + 2];
  double total = 0.0;
  double sx0 = 0.0, sx1 = 0.0, sx2 = 0.0, sy0 = 0.0, sy1 = 0.0, sy2 = 0.0;
  double c00 = 0.0, c01 = 0.0, c02 = 0.0, c10 = 0.0, c11 = 0.0, c12 = 0.0, c20 = 0.0, c21 = 0.0, c22 = 0.0;
  double a00 = 0.0, a01 = 0.0, a02 = 0.0, a11 = 0.0, a12 = 0.0, a22 = 0.0;  // source scatter
  double b00 = 0.0, b01 = 0.0, b02 = 0.0, b11 = 0.0, b12 = 0.0, b22 = 0.0;  // target scatter
  Eigen::Index count = 0;
  for (Eigen::Index i = first; i < n; ++i) {
    const double w2 = ws[i] * ws[i];
    if (w2 == 0.0) continue;  // missing: its coordinates may be NaN
    ++count;
    const double* x = xs + 3 * i;
    const double* y = ys + 3 * i;
    const double dx0 = x[0] - x0, dx1 = x[1] - x1, dx2 = x[2] - x2;
    const double dy0 = y[0] - y0, dy1 = y[1] - y1, dy2 = y[2] - y2;
    const double wx0 = w2 * dx0, wx1 = w2 * dx1, wx2 = w2 * dx2;
    const double wy0 = w2 * dy0, wy1 = w2 * dy1, wy2 = w2 * dy2;
    total += w2;
    sx0 += wx0, sx1 += wx1, sx2 += wx2;
    sy0 += wy0, sy1 += wy1, sy2 += wy2;
    c00 += dy0 * wx0, c01 += dy0 * wx1, c02 += dy0 * wx2;
    c10 += dy1 * wx0, c11 += dy1 * wx1, c12 += dy1 * wx2;
    c20 += dy2 * wx0, c21 += dy2 * wx1, c22 += dy2 * wx2;
    a00 += dx0 * wx0, a01 += dx0 * wx1, a02 += dx0 * wx2, a11 += dx1 * wx1, a12 += dx1 * wx2, a22 += dx2 * wx2;
    b00 += dy0 * wy0, b01 += dy0 * wy1, b02 += dy0 * wy2, b11 += dy1 * wy1, b12 += dy1 * wy2, b22 += dy2 * wy2;
  }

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
