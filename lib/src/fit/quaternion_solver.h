#pragma once
// The fast 3 x 3 step of the fit: the proper rotation R maximising tr(R^T C), found as
// the dominant eigenvector of Horn's (1987) symmetric 4 x 4 matrix N(C), with the
// eigenvalue by Halley's method on the characteristic quartic (Theobald 2005, "QCP")
// and the eigenvector as a column of adj(N - lambda I). It is exact to rounding
// only where the dominant eigenvalue is well separated; it says so, and the caller
// falls back to the SVD (eq. 20) otherwise. Private to the fit module.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <optional>

namespace osteoscale::detail {

/// The fast solver may decide only where its result is exact to rounding: every ratio of
/// C's singular values it depends on at least this (or 1000 x the user's degeneracy
/// tolerance). Its rotation error grows as eps / gap^2 (the iterated eigenvalue carries
/// eps / gap, the adjugate divides by the gap again; measured: 8.6e-12 at a gap of 5e-3),
/// so 2e-2 keeps it below ~1e-12, and no degeneracy test can fall between the two paths.
/// Anything closer goes to the SVD; anatomical landmark sets have ratios of 0.1 to 1.
constexpr double kFastPathMinRatio = 2e-2;

/// Invariants of C that bound its singular values without computing them.
struct CrossInvariants {
  double frobenius2 = 0.0;  ///< ||C||_F^2 = s1^2 + s2^2 + s3^2
  double cofactor2 = 0.0;   ///< ||cof C||_F^2 = s1^2 s2^2 + s1^2 s3^2 + s2^2 s3^2
  double determinant = 0.0; ///< det C = +-s1 s2 s3
};

inline CrossInvariants crossInvariants(const Eigen::Matrix3d& C) {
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
  // Row by row, then the rows: three short chains of additions rather than one of nine
  // (the quartic, and so the whole solve, waits for this sum).
  inv.cofactor2 = (k00 * k00 + k01 * k01 + k02 * k02) + (k10 * k10 + k11 * k11 + k12 * k12) +
                  (k20 * k20 + k21 * k21 + k22 * k22);
  inv.determinant = C(0, 0) * k00 + C(0, 1) * k01 + C(0, 2) * k02;
  return inv;
}

/// True only if sigma2 / sigma1 >= ratio: sigma2^2/sigma1^2 >= cof^2 / (3 ||C||^4), because
/// cof^2 <= 3 s1^2 s2^2 and ||C||^2 >= s1^2. (Squared: no root or division per fit.)
inline bool sigmaRatio21AtLeast(const CrossInvariants& inv, double ratio) {
  const double f2 = inv.frobenius2;
  return f2 > 0.0 && inv.cofactor2 >= 3.0 * ratio * ratio * f2 * f2;
}
/// True only if sigma3 / sigma1 >= ratio: |det C| = s1 s2 s3 <= s1^2 s3 and ||C||^3 >= s1^3,
/// so det^2 >= ratio^2 ||C||^6 suffices.
inline bool sigmaRatio31AtLeast(const CrossInvariants& inv, double ratio) {
  const double f2 = inv.frobenius2;
  return f2 > 0.0 && inv.determinant * inv.determinant >= ratio * ratio * f2 * f2 * f2;
}

struct ProperRotation {
  Eigen::Matrix3d rotation;  ///< det +1
  double trace_rc = 0.0;     ///< tr(R^T C) = s1 + s2 + sign(det C) s3
  /// R's quaternion, not normalised (R = R(q) / |q|^2): the helical angles come from it
  /// directly (helicalVector(const Eigen::Quaterniond&)).
  Eigen::Quaterniond quaternion;
};

/// The best proper rotation for C, or nothing when the eigen-gap of N relative to its
/// dominant eigenvalue is below @p min_relative_gap or the iteration does not converge; then
/// the result could lose accuracy, and the SVD must decide.
/// @param upper_bound  an upper bound on the dominant eigenvalue, e.g. sigma_x sigma_y
///                     (nuclear norm of C <= ||X||_F ||Y||_F), the start of the iteration.
std::optional<ProperRotation> bestProperRotation(const Eigen::Matrix3d& C, const CrossInvariants& inv,
                                                 double upper_bound, double min_relative_gap);

}  // namespace osteoscale::detail
