#include "quaternion_solver.h"

#include <cmath>
#include <limits>

namespace osteoscale::detail {

CrossInvariants crossInvariants(const Eigen::Matrix3d& C) {
  // Cofactors of C: the 2 x 2 minors, which also give det C by expansion along row 0.
  const double k00 = C(1, 1) * C(2, 2) - C(1, 2) * C(2, 1);
  const double k01 = C(1, 2) * C(2, 0) - C(1, 0) * C(2, 2);
  const double k02 = C(1, 0) * C(2, 1) - C(1, 1) * C(2, 0);
  const double k10 = C(0, 2) * C(2, 1) - C(0, 1) * C(2, 2);
  const double k11 = C(0, 0) * C(2, 2) - C(0, 2) * C(2, 0);
  const double k12 = C(0, 1) * C(2, 0) - C(0, 0) * C(2, 1);
  const double k20 = C(0, 1) * C(1, 2) - C(0, 2) * C(1, 1);
  const double k21 = C(0, 2) * C(1, 0) - C(0, 0) * C(1, 2);
  const double k22 = C(0, 0) * C(1, 1) - C(0, 1) * C(1, 0);
  CrossInvariants inv;
  inv.frobenius2 = C.squaredNorm();
  inv.cofactor2 = k00 * k00 + k01 * k01 + k02 * k02 + k10 * k10 + k11 * k11 + k12 * k12 + k20 * k20 + k21 * k21 +
                  k22 * k22;
  inv.determinant = C(0, 0) * k00 + C(0, 1) * k01 + C(0, 2) * k02;
  return inv;
}

double sigmaRatio21LowerBound(const CrossInvariants& inv) {
  if (!(inv.frobenius2 > 0.0)) return 0.0;
  return std::sqrt(inv.cofactor2 / 3.0) / inv.frobenius2;
}

double sigmaRatio31LowerBound(const CrossInvariants& inv) {
  if (!(inv.frobenius2 > 0.0)) return 0.0;
  return std::abs(inv.determinant) / (inv.frobenius2 * std::sqrt(inv.frobenius2));
}

std::optional<ProperRotation> bestProperRotation(const Eigen::Matrix3d& C, const CrossInvariants& inv,
                                                 double upper_bound, double min_relative_gap) {
  if (!(upper_bound > 0.0) || !std::isfinite(upper_bound)) return std::nullopt;
  // Horn's N with S_ab = sum x_a y_b = C(b, a); q^T N q = tr(R(q)^T C) for unit q.
  const double sxx = C(0, 0), syy = C(1, 1), szz = C(2, 2);
  const double sxy = C(1, 0), syx = C(0, 1), sxz = C(2, 0), szx = C(0, 2), syz = C(2, 1), szy = C(1, 2);
  Eigen::Matrix4d N;
  N << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,    //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,   //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;

  // det(N - l I) = l^4 + c2 l^2 + c1 l + c0: N is traceless, c2 = -2 ||C||^2, c1 = -8 det C.
  const double c2 = -2.0 * inv.frobenius2;
  const double c1 = -8.0 * inv.determinant;
  // c0 = det N by Laplace expansion in the 2 x 2 minors of rows 0-1 and rows 2-3.
  const auto minor01 = [&](int a, int b) { return N(0, a) * N(1, b) - N(0, b) * N(1, a); };
  const auto minor23 = [&](int a, int b) { return N(2, a) * N(3, b) - N(2, b) * N(3, a); };
  const double c0 = minor01(0, 1) * minor23(2, 3) - minor01(0, 2) * minor23(1, 3) + minor01(0, 3) * minor23(1, 2) +
                    minor01(1, 2) * minor23(0, 3) - minor01(1, 3) * minor23(0, 2) + minor01(2, 3) * minor23(0, 1);

  // Newton from above the largest root: the quartic has real roots only, so above the
  // largest it is increasing and convex and the iteration descends monotonically to it.
  double lambda = upper_bound;
  double slope = 0.0;
  bool converged = false;
  for (int iteration = 0; iteration < 64; ++iteration) {
    const double l2 = lambda * lambda;
    const double p = ((l2 + c2) * lambda + c1) * lambda + c0;
    slope = (4.0 * l2 + 2.0 * c2) * lambda + c1;
    if (!(slope > 0.0)) return std::nullopt;
    const double step = p / slope;
    lambda -= step;
    if (std::abs(step) <= 4.0 * std::numeric_limits<double>::epsilon() * lambda) {
      converged = true;
      break;
    }
  }
  if (!converged || !(lambda > 0.0)) return std::nullopt;
  // P'(l1) = prod_{j != 1} (l1 - l_j) = 8 (s2 + s3')(s1 + s3')(s1 + s2) <= 32 (l1 - l2)/2 l1^2,
  // so this bounds the relative gap (l1 - l2) / (2 l1) from below.
  slope = (4.0 * lambda * lambda + 2.0 * c2) * lambda + c1;
  if (!(slope >= 32.0 * min_relative_gap * lambda * lambda * lambda)) return std::nullopt;

  // adj(N - l1 I) = prod_{j != 1}(l_j - l1) q q^T: its column with the largest diagonal
  // entry is the eigenvector along its largest, best-determined component.
  Eigen::Matrix4d M = N;
  M.diagonal().array() -= lambda;
  const auto m01 = [&](int a, int b) { return M(0, a) * M(1, b) - M(0, b) * M(1, a); };
  const auto m23 = [&](int a, int b) { return M(2, a) * M(3, b) - M(2, b) * M(3, a); };
  const double s0 = m01(0, 1), s1 = m01(0, 2), s2 = m01(0, 3), s3 = m01(1, 2), s4 = m01(1, 3), s5 = m01(2, 3);
  const double t0 = m23(0, 1), t1 = m23(0, 2), t2 = m23(0, 3), t3 = m23(1, 2), t4 = m23(1, 3), t5 = m23(2, 3);
  Eigen::Matrix4d adj;
  adj(0, 0) = M(1, 1) * t5 - M(1, 2) * t4 + M(1, 3) * t3;
  adj(1, 0) = -M(1, 0) * t5 + M(1, 2) * t2 - M(1, 3) * t1;
  adj(2, 0) = M(1, 0) * t4 - M(1, 1) * t2 + M(1, 3) * t0;
  adj(3, 0) = -M(1, 0) * t3 + M(1, 1) * t1 - M(1, 2) * t0;
  adj(0, 1) = -M(0, 1) * t5 + M(0, 2) * t4 - M(0, 3) * t3;
  adj(1, 1) = M(0, 0) * t5 - M(0, 2) * t2 + M(0, 3) * t1;
  adj(2, 1) = -M(0, 0) * t4 + M(0, 1) * t2 - M(0, 3) * t0;
  adj(3, 1) = M(0, 0) * t3 - M(0, 1) * t1 + M(0, 2) * t0;
  adj(0, 2) = M(3, 1) * s5 - M(3, 2) * s4 + M(3, 3) * s3;
  adj(1, 2) = -M(3, 0) * s5 + M(3, 2) * s2 - M(3, 3) * s1;
  adj(2, 2) = M(3, 0) * s4 - M(3, 1) * s2 + M(3, 3) * s0;
  adj(3, 2) = -M(3, 0) * s3 + M(3, 1) * s1 - M(3, 2) * s0;
  adj(0, 3) = -M(2, 1) * s5 + M(2, 2) * s4 - M(2, 3) * s3;
  adj(1, 3) = M(2, 0) * s5 - M(2, 2) * s2 + M(2, 3) * s1;
  adj(2, 3) = -M(2, 0) * s4 + M(2, 1) * s2 - M(2, 3) * s0;
  adj(3, 3) = M(2, 0) * s3 - M(2, 1) * s1 + M(2, 2) * s0;
  Eigen::Index column = 0;
  adj.diagonal().cwiseAbs().maxCoeff(&column);
  Eigen::Vector4d q = adj.col(column);
  const double norm = q.norm();
  if (!(norm > 0.0) || !std::isfinite(norm)) return std::nullopt;
  q /= norm;

  const double w = q(0), x = q(1), y = q(2), z = q(3);
  ProperRotation result;
  Eigen::Matrix3d& R = result.rotation;
  R << w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),  //
      2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x),  //
      2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z;
  // From R itself rather than from lambda: it is what the scale (eq. 27) must match.
  result.trace_rc = R.cwiseProduct(C).sum();
  return result;
}

}  // namespace osteoscale::detail
