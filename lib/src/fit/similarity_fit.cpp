// The similarity fit of Challis (1995), with the corrections of notes/math.md.
// Equation numbers refer to the paper.

#include "osteoscale/fit.h"
#include "osteoscale/helical.h"

#include "moments_internal.h"
#include "quaternion_solver.h"
#include "sum_kernels.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <fmt/format.h>
#include <fmt/ranges.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cstdint>
#include <cctype>
#include <functional>
#include <cmath>
#include <limits>

namespace osteoscale {

namespace detail {

namespace {

/// The map A x + v of the vector loops for y = s R x + v: A = s R, row-major.
ResidualMap affineMapOf(const SimilarityTransform& t) {
  ResidualMap map;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) map.A[3 * r + c] = t.scale * t.rotation(r, c);
    map.v[r] = t.translation(r);
  }
  return map;
}

}  // namespace

#if defined(__SSE2__)
/// A mesh larger than the caches: the output is written with non-temporal stores, which
/// skip the read-for-ownership of every output line, so the pass moves the bytes of a
/// memcpy and no more. Two points (48 bytes, 16-byte aligned when the buffer is) per step.
/// Returns how many leading columns it wrote (0: not a case for streaming).
Eigen::Index transformPointsStreaming(const SimilarityTransform& t, const double* in, double* o, Eigen::Index n) {
  constexpr Eigen::Index kStreamingPoints = 1 << 16;  // 1.5 MB each way: past the L2 cache
  if (n < kStreamingPoints || (reinterpret_cast<std::uintptr_t>(o) % 16) != 0) return 0;
  static const detail::StreamingTransformFn avx2 = detail::transformStreamingAvx2();
  if (avx2) {
    avx2(affineMapOf(t), in, o, n);
    return n;
  }
  const Eigen::Matrix3d A = t.scale * t.rotation;
  const double a00 = A(0, 0), a01 = A(0, 1), a02 = A(0, 2), a10 = A(1, 0), a11 = A(1, 1), a12 = A(1, 2),
               a20 = A(2, 0), a21 = A(2, 1), a22 = A(2, 2);
  const double v0 = t.translation(0), v1 = t.translation(1), v2 = t.translation(2);
  Eigen::Index i = 0;
  for (; i + 2 <= n; i += 2, in += 6, o += 6) {
    // Both points read before anything is written: in place (o == in) stays correct.
    const double x0 = in[0], y0 = in[1], z0 = in[2], x1 = in[3], y1 = in[4], z1 = in[5];
    _mm_stream_pd(o, _mm_set_pd(a10 * x0 + a11 * y0 + a12 * z0 + v1, a00 * x0 + a01 * y0 + a02 * z0 + v0));
    _mm_stream_pd(o + 2, _mm_set_pd(a00 * x1 + a01 * y1 + a02 * z1 + v0, a20 * x0 + a21 * y0 + a22 * z0 + v2));
    _mm_stream_pd(o + 4, _mm_set_pd(a20 * x1 + a21 * y1 + a22 * z1 + v2, a10 * x1 + a11 * y1 + a12 * z1 + v1));
  }
  _mm_sfence();  // the streamed stores are visible before anyone reads the result
  return i;      // an odd last column is left to the caller's loop
}
#else
Eigen::Index transformPointsStreaming(const SimilarityTransform&, const double*, double*, Eigen::Index) { return 0; }
#endif

}  // namespace detail

namespace {

constexpr double kDegreesPerRadian = 180.0 / M_PI;

/// Principal variances of a scatter matrix, descending.
Eigen::Vector3d principalVariances(const Eigen::Matrix3d& scatter) {
  // The iterative solver, not computeDirect(): the closed form loses the small
  // eigenvalues of a nearly collinear set to rounding of the large one.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d ascending = solver.eigenvalues().cwiseMax(0.0);
  return {ascending(2), ascending(1), ascending(0)};
}

/// True when the spread sqrt(sigma^2) is nothing but rounding of the mean's magnitude.
bool coincident(double dispersion, const Eigen::Vector3d& mean) {
  // Squared on both sides: no square roots on the path of every fit.
  const double tolerance = 64.0 * std::numeric_limits<double>::epsilon();
  return dispersion <= 0.0 || dispersion <= tolerance * tolerance * mean.squaredNorm();
}

/// Rejects the configurations whose fit is not unique (notes/math.md), naming the
/// frame and the numbers.
/// Names the landmarks in a message; called only when there is an error to report, so a
/// fit of many landmarks does not format their names on every call.
using Context = std::function<std::string()>;

void checkGeometry(const CentredMoments& m, const Eigen::Vector3d& sigma, const FitOptions& options,
                   const Context& context) {
  const double tol = options.degeneracy_tolerance;
  const auto checkFrame = [&](const char* frame, double dispersion, const Eigen::Vector3d& mean,
                              const Eigen::Matrix3d& scatter) {
    if (coincident(dispersion, mean)) {
      throw CoincidentPointsError(fmt::format(
          "{}: all {} {} points coincide at ({:.6g}, {:.6g}, {:.6g}) mm (RMS spread {:.3g} mm); no fit is possible",
          context(), m.count, frame, mean.x(), mean.y(), mean.z(), std::sqrt(std::max(dispersion, 0.0))));
    }
    const Eigen::Vector3d variances = principalVariances(scatter);
    if (variances(1) < tol * variances(0)) {
      throw CollinearPointsError(fmt::format(
          "{}: the {} points are collinear (principal RMS spreads {:.6g}, {:.3g}, {:.3g} mm; variance ratio "
          "{:.3g} < tolerance {:.3g}); the rotation about their line is undetermined",
          context(), frame, std::sqrt(variances(0)), std::sqrt(variances(1)), std::sqrt(variances(2)),
          variances(1) / variances(0), tol));
    }
  };
  // Coincident or collinear points in either frame make C rank-deficient, so the cheap
  // test on C's singular values comes first; only a failing set pays for the per-frame
  // eigen-decompositions that name the frame and its spreads in the message.
  if (!(sigma(1) >= tol * sigma(0)) || sigma(0) == 0.0) {
    checkFrame("source", m.source_scatter.trace(), m.source_mean, m.source_scatter);
    checkFrame("target", m.target_scatter.trace(), m.target_mean, m.target_scatter);
    throw RankDeficientError(fmt::format(
        "{}: the cross-dispersion matrix C has rank < 2 (singular values {:.6g}, {:.3g}, {:.3g}; sigma2/sigma1 = "
        "{:.3g} < {:.3g}): source and target do not correspond in a way that determines a rotation",
        context(), sigma(0), sigma(1), sigma(2), sigma(1) / sigma(0), tol));
  }
  if (options.reflection == ReflectionMode::Allow) {
    if (m.count == 3) {
      throw HandednessUndecidableError(fmt::format(
          "{}: --reflection allow needs at least 4 non-coplanar landmarks, but only 3 have weight > 0; 3 points are "
          "always coplanar, so a mirror and a rotation fit them equally well. Say what you mean: use --reflection "
          "force (with --mirror-plane) to mirror the specimen, or --reflection forbid",
          context()));
    }
    if (sigma(2) < tol * sigma(0)) {
      throw HandednessUndecidableError(fmt::format(
          "{}: the landmarks are coplanar (singular values of C {:.6g}, {:.6g}, {:.3g}; sigma3/sigma1 = {:.3g} < "
          "{:.3g}), so a mirror and a rotation fit them equally well and handedness cannot be decided. Use "
          "--reflection force (with --mirror-plane) to mirror the specimen, or --reflection forbid",
          context(), sigma(0), sigma(1), sigma(2), sigma(2) / sigma(0), tol));
    }
  }
}

/// sqrt(E_min / W) for a candidate whose tr(R^T C) = trace_rc (notes/math.md).
double rmsFromMoments(const CentredMoments& m, double scale, double trace_rc) {
  const double sx2 = m.source_scatter.trace();
  const double sy2 = m.target_scatter.trace();
  // Expansion of eq. (25) as in eq. (26): sigma_y^2 + s^2 sigma_x^2 - 2 s tr(R^T C).
  const double e = sy2 + scale * scale * sx2 - 2.0 * scale * trace_rc;
  return std::sqrt(std::max(e, 0.0));
}

/// Eq. (27), corrected: s = tr(R^T C) / sigma_x^2 for a similarity fit, 1 for a rigid one.
double scaleFor(const CentredMoments& m, FitMode mode, double trace_rc) {
  return mode == FitMode::Similarity ? trace_rc / m.source_scatter.trace() : 1.0;
}

/// Eq. (28): sets @p t to y = s R x + v with v = ybar - s R xbar, from the measured
/// (unreflected) means. Written in place: a temporary copied into a result costs a
/// measurable 5 % of a 6-landmark fit.
void setTransform(SimilarityTransform& t, const CentredMoments& moments, double s, const Eigen::Matrix3d& R) {
  t.scale = s;
  t.rotation = R;
  t.translation = moments.target_mean - s * (R * moments.source_mean);
}

/// Force mode reflects the source, x -> M x, and the moments follow without another pass:
/// xbar -> M xbar, C -> C M, the source scatter -> M S M.
CentredMoments reflectedSource(const CentredMoments& moments, const Eigen::Matrix3d& mirror) {
  CentredMoments reflected = moments;
  reflected.source_mean = mirror * moments.source_mean;
  reflected.cross_dispersion = moments.cross_dispersion * mirror;
  reflected.source_scatter = mirror * moments.source_scatter * mirror;
  return reflected;
}

}  // namespace

Eigen::Matrix3Xd SimilarityTransform::apply(const Eigen::Matrix3Xd& points) const {
  return ((scale * rotation) * points).colwise() + translation;
}

void SimilarityTransform::applyTo(const Eigen::Matrix3Xd& points, Eigen::Matrix3Xd& out) const {
  if (out.cols() != points.cols()) out.resize(3, points.cols());
  const Eigen::Index streamed = detail::transformPointsStreaming(*this, points.data(), out.data(), points.cols());
  const Eigen::Matrix3d A = scale * rotation;
  const double* in = points.data() + 3 * streamed;
  double* o = out.data() + 3 * streamed;
  // Column by column, each read once and written once; reading all three coordinates
  // first makes the in-place case (out aliasing points) safe.
  for (Eigen::Index i = streamed; i < points.cols(); ++i, in += 3, o += 3) {
    const double x = in[0], y = in[1], z = in[2];
    o[0] = A(0, 0) * x + A(0, 1) * y + A(0, 2) * z + translation(0);
    o[1] = A(1, 0) * x + A(1, 1) * y + A(1, 2) * z + translation(1);
    o[2] = A(2, 0) * x + A(2, 1) * y + A(2, 2) * z + translation(2);
  }
}

SimilarityTransform SimilarityTransform::inverse() const {
  SimilarityTransform inv;
  inv.scale = 1.0 / scale;
  inv.rotation = rotation.transpose();
  // -(1/s) R^T v, entry by entry (no Eigen temporary read back with packed loads).
  for (int r = 0; r < 3; ++r) {
    inv.translation(r) = -inv.scale * (rotation(0, r) * translation(0) + rotation(1, r) * translation(1) +
                                       rotation(2, r) * translation(2));
  }
  return inv;
}

double HandednessDecision::margin() const { return std::abs(proper_rms - mirror_rms); }

double HandednessDecision::ratio() const {
  const double winner = std::min(proper_rms, mirror_rms);
  const double loser = std::max(proper_rms, mirror_rms);
  return winner > 0.0 ? loser / winner : std::numeric_limits<double>::infinity();
}

Eigen::Matrix3d reflectionMatrix(MirrorPlane plane) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  m(static_cast<int>(plane), static_cast<int>(plane)) = -1.0;
  return m;
}

namespace {

/// The reference path: eq. (20), C = U W V^T, by Eigen's two-sided Jacobi SVD. @p m has
/// the source already reflected in Force mode; @p moments is as measured.
MomentSolution solveBySvd(const CentredMoments& m, const CentredMoments& moments, const FitOptions& options,
                          const Context& context) {
  const bool force = options.reflection == ReflectionMode::Force;
  const Eigen::Matrix3d mirror = reflectionMatrix(options.mirror_plane);
  // Eq. (20): C = U W V^T.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.cross_dispersion, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sigma = svd.singularValues();
  checkGeometry(m, sigma, options, context);
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  const double det_uv = U.determinant() * V.determinant() < 0.0 ? -1.0 : 1.0;

  // Eq. (27) with tr(R^T C) = tr(D W).
  const auto scaleOf = [&](double trace_rc) { return scaleFor(m, options.mode, trace_rc); };
  const double trace_unconstrained = sigma(0) + sigma(1) + sigma(2);   // D = I: R = U V^T, eq. (23)
  const double trace_flipped = sigma(0) + sigma(1) - sigma(2);         // D = diag(1, 1, -1)

  MomentSolution solution;
  double d = 1.0;
  if (options.reflection == ReflectionMode::Allow) {
    // The unconstrained optimum U V^T has det = det U det V; its rival flips sigma3.
    HandednessDecision decision;
    const double rms_unconstrained = rmsFromMoments(m, scaleOf(trace_unconstrained), trace_unconstrained);
    const double rms_flipped = rmsFromMoments(m, scaleOf(trace_flipped), trace_flipped);
    decision.mirror_chosen = det_uv < 0.0;
    decision.proper_rms = decision.mirror_chosen ? rms_flipped : rms_unconstrained;
    decision.mirror_rms = decision.mirror_chosen ? rms_unconstrained : rms_flipped;
    solution.handedness = decision;
    setTransform(solution.rival.emplace(), moments, scaleOf(trace_flipped),
                 U * Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal() * V.transpose());
  } else {
    // Eq. (24): D = diag(1, 1, det U det V) keeps det R = +1.
    d = det_uv;
    solution.reflection_corrected = det_uv < 0.0;
  }
  const double trace_rc = d > 0.0 ? trace_unconstrained : trace_flipped;
  Eigen::Matrix3d R = U * Eigen::Vector3d(1.0, 1.0, d).asDiagonal() * V.transpose();
  const double s = scaleOf(trace_rc);
  if (force) R = R * mirror;  // y = s R_p (M x) + v = s (R_p M) x + v
  setTransform(solution.transform, moments, s, R);
  solution.mirrored = R.determinant() < 0.0;
  // R = R_p M for a mirror, and M^2 = I gives R_p = R M.
  solution.helical_vector = helicalVector(solution.mirrored ? Eigen::Matrix3d(R * mirror) : R);
  solution.rms_from_moments = rmsFromMoments(m, s, trace_rc);
  solution.used_svd = true;
  return solution;
}

/// tr(T^T C) for the candidate of @p near with det T = @p det, if @p near has one: the warm
/// start of that candidate's iteration (tr((R_p M)^T C) = tr(R_p^T C M) in Force mode).
inline std::optional<double> nearTrace(const MomentSolution* near, double det, const Eigen::Matrix3d& C) {
  if (!near) return std::nullopt;
  const auto traceWith = [&](const SimilarityTransform& t) -> std::optional<double> {
    if ((t.rotation.determinant() > 0.0) != (det > 0.0)) return std::nullopt;
    return t.rotation.cwiseProduct(C).sum();
  };
  if (std::optional<double> t = traceWith(near->transform)) return t;
  if (near->rival) return traceWith(*near->rival);
  return std::nullopt;
}

/// The quaternion path into @p solution (default-constructed), or false when it cannot
/// vouch for its accuracy (@p solution is then unspecified). @p m has the source already
/// reflected in Force mode; @p moments is as measured.
bool solveFast(const CentredMoments& m, const CentredMoments& moments, const FitOptions& options,
               const MomentSolution* near, MomentSolution& solution) {
  const double min_ratio = std::max(detail::kFastPathMinRatio, 1e3 * options.degeneracy_tolerance);
  const double sx2 = m.source_scatter.trace();
  const double sy2 = m.target_scatter.trace();
  if (coincident(sx2, m.source_mean) || coincident(sy2, m.target_mean)) return false;
  const detail::CrossInvariants inv = detail::crossInvariants(m.cross_dispersion);
  if (!detail::sigmaRatio21AtLeast(inv, min_ratio)) return false;
  const bool allow = options.reflection == ReflectionMode::Allow;
  if (allow && !detail::sigmaRatio31AtLeast(inv, min_ratio)) return false;

  // tr(R^T C) <= ||C||_* <= sigma_x sigma_y (Hoelder): Halley starts at the root for an
  // exact similarity and a little above it otherwise.
  const double bound = std::sqrt(sx2 * sy2);
  const bool force = options.reflection == ReflectionMode::Force;
  const std::optional<detail::ProperRotation> proper = detail::bestProperRotation(
      m.cross_dispersion, inv, bound, min_ratio, nearTrace(near, force ? -1.0 : 1.0, moments.cross_dispersion));
  if (!proper) return false;

  const auto scaleOf = [&](double trace_rc) { return scaleFor(m, options.mode, trace_rc); };
  const Eigen::Matrix3d mirror = reflectionMatrix(options.mirror_plane);
  Eigen::Matrix3d R = proper->rotation;
  double trace_rc = proper->trace_rc;
  // The quaternion of R, or of R_p for a mirror; the mirror candidate is declared out here
  // so that it outlives the branch that finds it.
  const Eigen::Quaterniond* proper_part = &proper->quaternion;
  std::optional<detail::ProperRotation> reflected;
  if (allow) {
    // The best mirror R_p' M: R_p' is the best proper rotation for C M, and
    // tr((R_p' M)^T C) = tr(R_p'^T C M). C M has C's invariants with det negated.
    detail::CrossInvariants mirrored_inv = inv;
    mirrored_inv.determinant = -inv.determinant;
    const Eigen::Matrix3d CM = m.cross_dispersion * mirror;
    reflected = detail::bestProperRotation(CM, mirrored_inv, bound, min_ratio,
                                           nearTrace(near, -1.0, moments.cross_dispersion));
    if (!reflected) return false;
    const Eigen::Matrix3d R_mirror = reflected->rotation * mirror;
    HandednessDecision decision;
    decision.mirror_chosen = reflected->trace_rc > proper->trace_rc;
    decision.proper_rms = rmsFromMoments(m, scaleOf(proper->trace_rc), proper->trace_rc);
    decision.mirror_rms = rmsFromMoments(m, scaleOf(reflected->trace_rc), reflected->trace_rc);
    solution.handedness = decision;
    if (decision.mirror_chosen) {
      setTransform(solution.rival.emplace(), moments, scaleOf(proper->trace_rc), proper->rotation);
      R = R_mirror;
      trace_rc = reflected->trace_rc;
      proper_part = &reflected->quaternion;
    } else {
      setTransform(solution.rival.emplace(), moments, scaleOf(reflected->trace_rc), R_mirror);
    }
  } else {
    // Eq. (24): the unconstrained optimum U V^T has det U det V = sign(det C); the best
    // proper rotation differs from it exactly when that is negative.
    solution.reflection_corrected = inv.determinant < 0.0;
  }
  const double s = scaleOf(trace_rc);
  if (options.reflection == ReflectionMode::Force) R = R * mirror;  // y = s R_p (M x) + v
  setTransform(solution.transform, moments, s, R);
  // det R = -1 exactly when a mirror was chosen or forced: no determinant needed.
  solution.mirrored = force || (solution.handedness && solution.handedness->mirror_chosen);
  solution.helical_vector = helicalVector(*proper_part);
  solution.rms_from_moments = rmsFromMoments(m, s, trace_rc);
  return true;
}

MomentSolution solve(const CentredMoments& moments, const FitOptions& options, const Context& context,
                     const MomentSolution* near = nullptr) {
  if (moments.count < 3) {
    throw TooFewLandmarksError(
        fmt::format("{}: {} landmark(s) with weight > 0, but a fit needs at least 3", context(), moments.count));
  }
  const CentredMoments* effective = &moments;
  CentredMoments reflected;
  if (options.reflection == ReflectionMode::Force) {
    reflected = reflectedSource(moments, reflectionMatrix(options.mirror_plane));
    effective = &reflected;
  }
  const CentredMoments& m = *effective;
  MomentSolution solution;
  if (options.solver == RotationSolver::Fast && solveFast(m, moments, options, near, solution)) return solution;
  solution = solveBySvd(m, moments, options, context);
  return solution;
}

}  // namespace

MomentSolution solveFromMoments(const CentredMoments& moments, const FitOptions& options,
                                std::string_view context, const MomentSolution* near) {
  return solve(moments, options, [context] { return std::string(context); }, near);
}

namespace {

std::string landmarkName(const std::vector<std::string>& names, Eigen::Index i) {
  return names.empty() ? "#" + std::to_string(i + 1) : names[static_cast<std::size_t>(i)];
}

void requireEqualSizes(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
                       const std::vector<std::string>& names) {
  const Eigen::Index n = source.cols();
  if (target.cols() != n || weights.size() != n || (!names.empty() && static_cast<Eigen::Index>(names.size()) != n)) {
    throw InvalidArgumentError(fmt::format("fit inputs disagree in size: {} source points, {} target points, {} "
                                           "weights, {} names",
                                           n, target.cols(), weights.size(), names.size()));
  }
}

}  // namespace

void validateFitInputs(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
                       const std::vector<std::string>& names) {
  requireEqualSizes(source, target, weights, names);
  for (Eigen::Index i = 0; i < source.cols(); ++i) {
    const double w = weights(i);
    if (!std::isfinite(w) || w < 0.0) {
      throw InvalidWeightError(fmt::format("landmark '{}': weight {} is {}; weights must be finite and >= 0 (0 marks "
                                           "a missing landmark)",
                                           landmarkName(names, i), w, std::isfinite(w) ? "negative" : "not finite"));
    }
    if (w == 0.0) continue;
    for (const auto& [frame, points] : {std::pair<const char*, const Eigen::Matrix3Xd*>{"source", &source},
                                        std::pair<const char*, const Eigen::Matrix3Xd*>{"target", &target}}) {
      const Eigen::Vector3d p = points->col(i);
      if (!p.allFinite()) {
        throw NonFiniteCoordinateError(fmt::format("landmark '{}': the {} coordinates ({}, {}, {}) are not finite",
                                                   landmarkName(names, i), frame, p.x(), p.y(), p.z()));
      }
    }
  }
}

namespace {

bool allFinite(const CentredMoments& m) {
  // x * 0 is +-0 for a finite x and NaN for an infinity or a NaN, so one sum of such
  // products answers for all 34 values, without Eigen's allFinite() branch per entry
  // (which was ~200 instructions of a 6-landmark fit).
  const auto poison = [](const auto& values) { return (values.array() * 0.0).sum(); };
  return m.total_weight * 0.0 + poison(m.source_mean) + poison(m.target_mean) + poison(m.cross_dispersion) +
             poison(m.source_scatter) + poison(m.target_scatter) ==
         0.0;
}

std::string describeLandmarks(const Eigen::VectorXd& weights, const std::vector<std::string>& names) {
  std::vector<std::string> used;
  std::vector<std::string> missing;
  for (Eigen::Index i = 0; i < weights.size(); ++i) {
    (weights(i) > 0.0 ? used : missing).push_back(landmarkName(names, i));
  }
  std::string text = fmt::format("landmarks [{}]", fmt::join(used, ", "));
  if (!missing.empty()) text += fmt::format(" (weight 0, left out: [{}])", fmt::join(missing, ", "));
  return text;
}

/// The residual pass: r_i = s R x_i + v - y_i and |r_i| for every landmark, and the
/// weighted sums of |r|^2 over w > 0 of the fit and of its rival. Straight from the data,
/// which is more accurate than the moment identity when the fit is nearly exact (that
/// loses ~sqrt(eps) of the spread to cancellation).
struct ResidualSums {
  double fit = 0.0;
  double rival = 0.0;
};

ResidualSums computeResiduals(const SimilarityTransform& fit, const SimilarityTransform* rival,
                              const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights, bool equal_weights, Eigen::Matrix3Xd& residuals) {
  const Eigen::Index n = source.cols();
  // Equal weights w: the loop sums |r|^2 alone, and w^2 scales the sum once.
  const double* w = equal_weights ? nullptr : weights.data();
  const double scale = equal_weights ? weights(0) * weights(0) : 1.0;
  ResidualSums sums;
  sums.fit = scale * detail::computeResiduals()(detail::affineMapOf(fit), source.data(), target.data(), w, n,
                                                residuals.data());
  if (rival) {
    // Into scratch columns: only the rival's sum is kept. Allow mode only.
    Eigen::Matrix3Xd scratch(3, n);
    sums.rival = scale * detail::computeResiduals()(detail::affineMapOf(*rival), source.data(), target.data(), w, n,
                                                    scratch.data());
  }
  return sums;
}

}  // namespace

Eigen::Vector3d FitResult::singularValues() const {
  // C M has the singular values of C: a reflection is orthogonal.
  return Eigen::JacobiSVD<Eigen::Matrix3d>(moments.cross_dispersion).singularValues();
}

void detail::computeCheckedMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                   const Eigen::VectorXd& weights, const std::vector<std::string>& names,
                                   MomentPassFacts& facts, CentredMoments& moments) {
  requireEqualSizes(source, target, weights, names);
  detail::computeMoments(source, target, weights, facts, moments);
  // Weights before the first w != 0 are +-0; a negative one after it set a sign bit.
  if (!allFinite(moments) || (facts.negative_sign_seen && !(weights.minCoeff() >= 0.0))) {
    validateFitInputs(source, target, weights, names);
    throw InvalidArgumentError(fmt::format(
        "the fit's sums overflow: coordinates up to {:.3g} mm (source) and {:.3g} mm (target) are too large to "
        "square in double precision",
        source.cwiseAbs().maxCoeff(), target.cwiseAbs().maxCoeff()));
  }
}

CentredMoments computeCheckedMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                     const Eigen::VectorXd& weights, const std::vector<std::string>& names) {
  detail::MomentPassFacts facts;
  CentredMoments moments;
  detail::computeCheckedMoments(source, target, weights, names, facts, moments);
  return moments;
}

std::string FitResult::landmarkName(Eigen::Index i) const { return osteoscale::landmarkName(names, i); }

LandmarkResidual FitResult::landmark(Eigen::Index i) const {
  LandmarkResidual r;
  r.name = landmarkName(i);
  r.weight = weights(i);
  r.residual = residuals.col(i);
  r.distance = distance(i);
  return r;
}

void fitSimilarity(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
                   const FitOptions& options, const std::vector<std::string>& names, FitResult& result) {
  const Eigen::Index n = source.cols();
  detail::MomentPassFacts facts;
  detail::computeCheckedMoments(source, target, weights, names, facts, result.moments);
  const MomentSolution solution =
      solve(result.moments, options, [&] { return describeLandmarks(weights, names); });

  result.options = options;
  result.transform = solution.transform;
  result.inverse = solution.transform.inverse();
  result.determinant = solution.transform.determinant();
  result.reflection_corrected = solution.reflection_corrected;
  result.mirrored = solution.mirrored;
  result.used_svd = solution.used_svd;
  result.handedness = solution.handedness;
  result.used_landmarks = result.moments.count;
  result.total_weight = result.moments.total_weight;
  result.names = names;
  result.weights = weights;
  result.unmatched.clear();
  result.warnings.clear();
  result.mirror_plane.reset();

  result.residuals.resize(3, n);
  const SimilarityTransform* rival = solution.rival ? &*solution.rival : nullptr;
  const ResidualSums sums = computeResiduals(solution.transform, rival, source, target, weights,
                                             facts.equal_weights, result.residuals);
  result.rms = std::sqrt(sums.fit / result.total_weight);
  if (rival) {
    HandednessDecision& decision = *result.handedness;
    const double rival_rms = std::sqrt(sums.rival / result.total_weight);
    (decision.mirror_chosen ? decision.mirror_rms : decision.proper_rms) = result.rms;
    (decision.mirror_chosen ? decision.proper_rms : decision.mirror_rms) = rival_rms;
  }

  if (solution.mirrored) result.mirror_plane = options.mirror_plane;  // R = R_p M across it
  result.helical_angles_deg = kDegreesPerRadian * solution.helical_vector;

  if (solution.reflection_corrected) {
    result.warnings.push_back(fmt::format(
        "the unconstrained optimum was a reflection (det U det V = -1); the eq. 24 correction was applied to keep "
        "det R = +1 (sigma3 = {:.3g}). If the specimen is the other side of the body, use --reflection allow or "
        "force",
        result.singularValues()(2)));
  }
  if (result.handedness) {
    const HandednessDecision& h = *result.handedness;
    if (h.ratio() < options.handedness_warning_ratio) {
      result.warnings.push_back(fmt::format(
          "handedness is weakly determined: the best {} fit has RMS {:.4g} mm and the best {} fit {:.4g} mm "
          "(ratio {:.3g} < {:.3g}); consider --reflection force or forbid",
          h.mirror_chosen ? "mirrored" : "proper", std::min(h.proper_rms, h.mirror_rms),
          h.mirror_chosen ? "proper" : "mirrored", std::max(h.proper_rms, h.mirror_rms), h.ratio(),
          options.handedness_warning_ratio));
    }
  }
}

FitResult fitSimilarity(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                        const Eigen::VectorXd& weights, const FitOptions& options,
                        const std::vector<std::string>& names) {
  FitResult result;
  fitSimilarity(source, target, weights, options, names, result);
  return result;
}

FitResult fitSimilarity(const LandmarkPairs& pairs, const FitOptions& options) {
  FitResult result = fitSimilarity(pairs.source, pairs.target, pairs.weights, options, pairs.names);
  result.unmatched = pairs.source_only;
  result.unmatched.insert(result.unmatched.end(), pairs.target_only.begin(), pairs.target_only.end());
  return result;
}

namespace {
std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}
}  // namespace

ReflectionMode parseReflectionMode(std::string_view text) {
  const std::string t = lower(text);
  if (t == "forbid") return ReflectionMode::Forbid;
  if (t == "allow") return ReflectionMode::Allow;
  if (t == "force") return ReflectionMode::Force;
  throw InvalidArgumentError(fmt::format("unknown reflection mode '{}' (use forbid, allow or force)", text));
}

MirrorPlane parseMirrorPlane(std::string_view text) {
  const std::string t = lower(text);
  if (t == "x") return MirrorPlane::X;
  if (t == "y") return MirrorPlane::Y;
  if (t == "z") return MirrorPlane::Z;
  throw InvalidArgumentError(fmt::format("unknown mirror plane '{}' (use x, y or z)", text));
}

FitMode parseFitMode(std::string_view text) {
  const std::string t = lower(text);
  if (t == "similarity") return FitMode::Similarity;
  if (t == "rigid") return FitMode::Rigid;
  throw InvalidArgumentError(fmt::format("unknown fit mode '{}' (use similarity or rigid)", text));
}

std::string_view reflectionModeName(ReflectionMode mode) noexcept {
  switch (mode) {
    case ReflectionMode::Forbid: return "forbid";
    case ReflectionMode::Allow: return "allow";
    case ReflectionMode::Force: return "force";
  }
  return "forbid";
}

std::string_view mirrorPlaneName(MirrorPlane plane) noexcept {
  switch (plane) {
    case MirrorPlane::X: return "x";
    case MirrorPlane::Y: return "y";
    case MirrorPlane::Z: return "z";
  }
  return "x";
}

std::string_view fitModeName(FitMode mode) noexcept {
  return mode == FitMode::Rigid ? "rigid" : "similarity";
}

}  // namespace osteoscale
