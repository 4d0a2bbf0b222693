#include "quaternion_solver.h"

#include <array>
#include <cmath>
#include <limits>

namespace osteoscale::detail {

namespace {

/// Horn's symmetric 4 x 4 matrix N, its upper triangle, with S_ab = sum x_a y_b = C(b, a);
/// q^T N q = tr(R(q)^T C) for unit q. Plain scalars throughout: this runs once per fit and
/// per fold, and Eigen's comma-initialised matrices read back with packed loads stall
/// store forwarding.
struct HornMatrix {
  double n00, n01, n02, n03, n11, n12, n13, n22, n23, n33;
};

inline HornMatrix hornMatrix(const Eigen::Matrix3d& C) {
  const double sxx = C(0, 0), syy = C(1, 1), szz = C(2, 2);
  const double sxy = C(1, 0), syx = C(0, 1), sxz = C(2, 0), szx = C(0, 2), syz = C(2, 1), szy = C(1, 2);
  return {sxx + syy + szz, syz - szy, szx - sxz, sxy - syx, sxx - syy - szz, sxy + syx, szx + sxz,
          -sxx + syy - szz, syz + szy, -sxx - syy + szz};
}

/// The largest root of det(N - l I) = l^4 + c2 l^2 + c1 l + c0, by Halley's method from
/// @p upper_bound above it; none when it does not converge.
inline std::optional<double> largestRoot(double c2, double c1, double c0, double upper_bound) {
  // The quartic has real roots only, so above the largest it is increasing and convex,
  // and each step, 2 P P' / (2 P'^2 - P P''), lands between the root and the current
  // point (with S_k = sum_j (l - l_j)^-k the step is 2 S_1 / (S_1^2 + S_2), at least
  // Newton's 1 / S_1 and at most l - l_1). It converges cubically: from the Hoelder bound
  // of a real landmark set (~1e-4 above the root), two steps instead of Newton's three.
  double lambda = upper_bound;
  const double eps = std::numeric_limits<double>::epsilon();
  for (int iteration = 0; iteration < 64; ++iteration) {
    const double l2 = lambda * lambda;
    const double p = ((l2 + c2) * lambda + c1) * lambda + c0;
    const double slope = (4.0 * l2 + 2.0 * c2) * lambda + c1;
    if (!(slope > 0.0)) return std::nullopt;
    // The step's error bound, with gap = l1 - l2 >= P'/(16 l^2) (see below) and the sum of
    // 1 / (l1 - l_j) over the three other roots at most 3 / gap: Halley's error after the
    // step is at most 9 h^3 / gap^2. Stop once that is below rounding, so no iteration is
    // spent only to observe a negligible step. In the scale-free ratios h / l and P' / l^3
    // (at most 8), 9 (16 l^2)^2 h^3 <= eps l P'^2 cannot overflow.
    const double curvature = 12.0 * l2 + 2.0 * c2;
    const double step = 2.0 * p * slope / (2.0 * slope * slope - p * curvature);
    const double relative = step / lambda;
    const double relative_slope = slope / (l2 * lambda);
    const bool negligible_error = 2304.0 * relative * relative * relative <= eps * relative_slope * relative_slope;
    lambda -= step;
    if (std::abs(step) <= 4.0 * eps * lambda || negligible_error) return lambda;
  }
  return std::nullopt;
}

/// The eigenvector of N for eigenvalue @p lambda, unnormalised: adj(N - l1 I) =
/// prod_{j != 1}(l_j - l1) q q^T, and its column with the largest diagonal entry is the
/// eigenvector along its largest, best-determined component. M = N - l1 I is symmetric,
/// so its adjugate is too, and a column is a row of cofactors.
inline std::array<double, 4> eigenvector(const HornMatrix& n, double lambda) {
  const double m00 = n.n00 - lambda, m11 = n.n11 - lambda, m22 = n.n22 - lambda, m33 = n.n33 - lambda;
  const double m01 = n.n01, m02 = n.n02, m03 = n.n03, m12 = n.n12, m13 = n.n13, m23 = n.n23;
  // 2 x 2 minors of rows 2-3 (t) and rows 0-1 (u), by their column pairs.
  const double t01 = m02 * m13 - m12 * m03, t02 = m02 * m23 - m22 * m03, t03 = m02 * m33 - m23 * m03;
  const double t12 = m12 * m23 - m22 * m13, t13 = m12 * m33 - m23 * m13, t23 = m22 * m33 - m23 * m23;
  const double u01 = m00 * m11 - m01 * m01, u02 = m00 * m12 - m02 * m01, u03 = m00 * m13 - m03 * m01;
  const double u12 = m01 * m12 - m02 * m11, u13 = m01 * m13 - m03 * m11, u23 = m02 * m13 - m03 * m12;
  const double d0 = m11 * t23 - m12 * t13 + m13 * t12;
  const double d1 = m00 * t23 - m02 * t03 + m03 * t02;
  const double d2 = m03 * u13 - m13 * u03 + m33 * u01;
  const double d3 = m02 * u12 - m12 * u02 + m22 * u01;
  const double a0 = std::abs(d0), a1 = std::abs(d1), a2 = std::abs(d2), a3 = std::abs(d3);
  if (a0 >= a1 && a0 >= a2 && a0 >= a3) {
    return {d0, -m01 * t23 + m02 * t13 - m03 * t12, m01 * t13 - m11 * t03 + m13 * t01, -m01 * t12 + m11 * t02 - m12 * t01};
  }
  if (a1 >= a2 && a1 >= a3) {
    return {-m01 * t23 + m12 * t03 - m13 * t02, d1, -m00 * t13 + m01 * t03 - m03 * t01, m00 * t12 - m01 * t02 + m02 * t01};
  }
  if (a2 >= a3) {
    return {m13 * u23 - m23 * u13 + m33 * u12, -m03 * u23 + m23 * u03 - m33 * u02, d2, -m03 * u12 + m13 * u02 - m23 * u01};
  }
  return {-m12 * u23 + m22 * u13 - m23 * u12, m02 * u23 - m22 * u03 + m23 * u02, -m02 * u13 + m12 * u03 - m23 * u01, d3};
}

/// The rotation of quaternion @p q, which need not be normalised (one division, no square
/// root on the fit's critical path), and tr(R^T C).
inline std::optional<ProperRotation> rotationOf(const std::array<double, 4>& q, const Eigen::Matrix3d& C) {
  const double norm2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  if (!(norm2 > 0.0) || !std::isfinite(norm2)) return std::nullopt;
  // R(q) / |q|^2. tr(R^T C) = tr(R(q)^T C) / |q|^2 is summed from G = R(q) while the
  // division runs, rather than from R after it.
  const double inv_norm2 = 1.0 / norm2;
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double g00 = w * w + x * x - y * y - z * z, g01 = 2.0 * (x * y - w * z), g02 = 2.0 * (x * z + w * y);
  const double g10 = 2.0 * (x * y + w * z), g11 = w * w - x * x + y * y - z * z, g12 = 2.0 * (y * z - w * x);
  const double g20 = 2.0 * (x * z - w * y), g21 = 2.0 * (y * z + w * x), g22 = w * w - x * x - y * y + z * z;
  // Row by row, then the rows: three short chains instead of one of nine additions.
  const double trace_q = (g00 * C(0, 0) + g01 * C(0, 1) + g02 * C(0, 2)) +
                         (g10 * C(1, 0) + g11 * C(1, 1) + g12 * C(1, 2)) +
                         (g20 * C(2, 0) + g21 * C(2, 1) + g22 * C(2, 2));
  ProperRotation result;
  result.quaternion = Eigen::Quaterniond(w, x, y, z);
  Eigen::Matrix3d& R = result.rotation;
  R(0, 0) = g00 * inv_norm2, R(0, 1) = g01 * inv_norm2, R(0, 2) = g02 * inv_norm2;
  R(1, 0) = g10 * inv_norm2, R(1, 1) = g11 * inv_norm2, R(1, 2) = g12 * inv_norm2;
  R(2, 0) = g20 * inv_norm2, R(2, 1) = g21 * inv_norm2, R(2, 2) = g22 * inv_norm2;
  // From the rotation itself rather than from lambda: it is what the scale (eq. 27) must match.
  result.trace_rc = trace_q * inv_norm2;
  return result;
}

}  // namespace

std::optional<ProperRotation> bestProperRotation(const Eigen::Matrix3d& C, const CrossInvariants& inv,
                                                 double upper_bound, double min_relative_gap) {
  if (!(upper_bound > 0.0) || !std::isfinite(upper_bound)) return std::nullopt;
  // Halley's step multiplies up to ~ ||C||^7: beyond this range (coordinates outside
  // ~1e-20 to 1e20 mm) it could underflow or overflow, and the SVD decides instead.
  if (!(inv.frobenius2 >= 1e-80 && inv.frobenius2 <= 1e80)) return std::nullopt;
  const HornMatrix n = hornMatrix(C);
  // det(N - l I) = l^4 + c2 l^2 + c1 l + c0, whose roots are s1 + s2 + s3', s1 - s2 - s3',
  // -s1 + s2 - s3', -s1 - s2 + s3' (s3' = sign(det C) s3): c2 = -2 ||C||^2, c1 = -8 det C and
  // c0 = (s1^2 - (s2 + s3')^2)(s1^2 - (s2 - s3')^2) = ||C||^4 - 4 ||cof C||^2, all from the
  // invariants already at hand (no 4 x 4 determinant of N).
  const double c2 = -2.0 * inv.frobenius2;
  const double c1 = -8.0 * inv.determinant;
  const double c0 = inv.frobenius2 * inv.frobenius2 - 4.0 * inv.cofactor2;
  const std::optional<double> root = largestRoot(c2, c1, c0, upper_bound);
  if (!root || !(*root > 0.0)) return std::nullopt;
  const double lambda = *root;
  // P'(l1) = prod_{j != 1} (l1 - l_j) = 8 (s2 + s3')(s1 + s3')(s1 + s2) <= 32 (l1 - l2)/2 l1^2,
  // so this bounds the relative gap (l1 - l2) / (2 l1) from below.
  const double slope = (4.0 * lambda * lambda + 2.0 * c2) * lambda + c1;
  if (!(slope >= 32.0 * min_relative_gap * lambda * lambda * lambda)) return std::nullopt;
  return rotationOf(eigenvector(n, lambda), C);
}

}  // namespace osteoscale::detail
