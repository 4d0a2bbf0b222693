// The similarity fit of Challis (1995), with the corrections of docs/math.md. Equation
// numbers refer to the paper.

#include "osteoscale/fit/fit.h"
#include "osteoscale/fit/helical.h"
#include "osteoscale/core/text_fields.h"

#include "moment_solver.h"
#include "quaternion_solver.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>

namespace osteoscale {

using detail::MomentSolution;
using detail::RotationSolver;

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
  const double tolerance = 64.0 * std::numeric_limits<double>::epsilon();
  return dispersion <= 0.0 || dispersion <= tolerance * tolerance * mean.squaredNorm();
}

/// Names the landmarks in a message; called only when there is an error to report.
using Context = std::function<std::string()>;

/// Rejects the configurations whose fit is not unique (docs/math.md, "Degenerate cases"),
/// naming the frame and the numbers.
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

/// sqrt(E_min / W) for a candidate whose tr(R^T C) = trace_rc (docs/math.md, "Residual").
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
/// measurable share of a 6-landmark fit.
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
  const Eigen::Matrix3d A = scale * rotation;
  const double* in = points.data();
  double* o = out.data();
  // Column by column, each read once and written once; reading all three coordinates
  // first makes the in-place case (out aliasing points) safe.
  for (Eigen::Index i = 0; i < points.cols(); ++i, in += 3, o += 3) {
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
  inv.translation = -inv.scale * (inv.rotation * translation);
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

/// Allow mode: the best proper and the best mirrored candidate, of traces tr(R^T C)
/// @p proper_trace and @p mirror_trace, compared by their RMS from the moments.
HandednessDecision compareHandedness(const CentredMoments& m, FitMode mode, double proper_trace, double mirror_trace) {
  HandednessDecision decision;
  decision.mirror_chosen = mirror_trace > proper_trace;
  decision.proper_rms = rmsFromMoments(m, scaleFor(m, mode, proper_trace), proper_trace);
  decision.mirror_rms = rmsFromMoments(m, scaleFor(m, mode, mirror_trace), mirror_trace);
  return decision;
}

/// The end both paths share: eqs. (27) and (28) for the chosen @p R (in Force mode its
/// proper part R_p, as y = s R_p (M x) + v = s (R_p M) x + v), and the residual.
void completeSolution(MomentSolution& solution, const CentredMoments& m, const CentredMoments& moments,
                      const FitOptions& options, Eigen::Matrix3d R, double trace_rc) {
  const double s = scaleFor(m, options.mode, trace_rc);
  if (options.reflection == ReflectionMode::Force) R = R * reflectionMatrix(options.mirror_plane);
  setTransform(solution.transform, moments, s, R);
  solution.mirrored = R.determinant() < 0.0;
  solution.rms_from_moments = rmsFromMoments(m, s, trace_rc);
}

/// The reference path: eq. (20), C = U W V^T, by Eigen's two-sided Jacobi SVD. @p m has
/// the source already reflected in Force mode; @p moments is as measured.
MomentSolution solveBySvd(const CentredMoments& m, const CentredMoments& moments, const FitOptions& options,
                          const Context& context) {
  // Eq. (20): C = U W V^T.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.cross_dispersion, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sigma = svd.singularValues();
  checkGeometry(m, sigma, options, context);
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  const double det_uv = U.determinant() * V.determinant() < 0.0 ? -1.0 : 1.0;
  // tr(R^T C) = tr(D W): D = I gives R = U V^T (eq. 23), of det U det V; D = diag(1, 1, -1)
  // its rival of the other handedness.
  const double trace_unconstrained = sigma(0) + sigma(1) + sigma(2);
  const double trace_flipped = sigma(0) + sigma(1) - sigma(2);
  const auto rotationWith = [&](double d) { return Eigen::Matrix3d(U * Eigen::Vector3d(1.0, 1.0, d).asDiagonal() * V.transpose()); };

  MomentSolution solution;
  double d = 1.0;
  if (options.reflection == ReflectionMode::Allow) {
    const bool proper_unconstrained = det_uv > 0.0;
    solution.handedness = compareHandedness(m, options.mode, proper_unconstrained ? trace_unconstrained : trace_flipped,
                                            proper_unconstrained ? trace_flipped : trace_unconstrained);
    setTransform(solution.rival.emplace(), moments, scaleFor(m, options.mode, trace_flipped), rotationWith(-1.0));
  } else {
    // Eq. (24): D = diag(1, 1, det U det V) keeps det R = +1.
    d = det_uv;
    solution.reflection_corrected = det_uv < 0.0;
  }
  completeSolution(solution, m, moments, options, rotationWith(d), d > 0.0 ? trace_unconstrained : trace_flipped);
  solution.used_svd = true;
  return solution;
}

/// The quaternion path into @p solution (default-constructed), or false when it cannot
/// vouch for its accuracy (@p solution is then unspecified). @p m has the source already
/// reflected in Force mode; @p moments is as measured.
bool solveFast(const CentredMoments& m, const CentredMoments& moments, const FitOptions& options,
               MomentSolution& solution) {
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
  const std::optional<detail::ProperRotation> proper = detail::bestProperRotation(
      m.cross_dispersion, inv, bound, min_ratio);
  if (!proper) return false;

  Eigen::Matrix3d R = proper->rotation;
  double trace_rc = proper->trace_rc;
  // The quaternion of R, or of R_p for a mirror; the mirror candidate is declared out here
  // so that it outlives the branch that finds it.
  const Eigen::Quaterniond* proper_part = &proper->quaternion;
  std::optional<detail::ProperRotation> reflected;
  if (allow) {
    // The best mirror R_p' M: R_p' is the best proper rotation for C M, and
    // tr((R_p' M)^T C) = tr(R_p'^T C M). C M has C's invariants with det negated.
    const Eigen::Matrix3d mirror = reflectionMatrix(options.mirror_plane);
    detail::CrossInvariants mirrored_inv = inv;
    mirrored_inv.determinant = -inv.determinant;
    reflected = detail::bestProperRotation(m.cross_dispersion * mirror, mirrored_inv, bound, min_ratio);
    if (!reflected) return false;
    const Eigen::Matrix3d R_mirror = reflected->rotation * mirror;
    solution.handedness = compareHandedness(m, options.mode, proper->trace_rc, reflected->trace_rc);
    const bool mirror_chosen = solution.handedness->mirror_chosen;
    setTransform(solution.rival.emplace(), moments,
                 scaleFor(m, options.mode, mirror_chosen ? proper->trace_rc : reflected->trace_rc),
                 mirror_chosen ? proper->rotation : R_mirror);
    if (mirror_chosen) {
      R = R_mirror;
      trace_rc = reflected->trace_rc;
      proper_part = &reflected->quaternion;
    }
  } else {
    // Eq. (24): the unconstrained optimum U V^T has det U det V = sign(det C); the best
    // proper rotation differs from it exactly when that is negative.
    solution.reflection_corrected = inv.determinant < 0.0;
  }
  completeSolution(solution, m, moments, options, R, trace_rc);
  solution.proper_quaternion = *proper_part;
  return true;
}

MomentSolution solve(const CentredMoments& moments, const FitOptions& options, const Context& context,
                     RotationSolver solver) {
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
  if (solver == RotationSolver::Fast && solveFast(m, moments, options, solution)) return solution;
  solution = solveBySvd(m, moments, options, context);
  return solution;
}

std::string landmarkName(const std::vector<std::string>& names, Eigen::Index i) {
  return names.empty() ? "#" + std::to_string(i + 1) : names[static_cast<std::size_t>(i)];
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

/// The residual pass: r_i = s R x_i + v - y_i for every landmark (NaN where a missing one
/// has no coordinates), and sum w_i^2 |r_i|^2 over w > 0. Straight from the data, which is
/// more accurate than the moment identity when the fit is nearly exact.
double computeResiduals(const SimilarityTransform& t, const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                        const Eigen::VectorXd& weights, Eigen::Matrix3Xd& residuals) {
  residuals.resize(3, source.cols());
  const Eigen::Matrix3d A = t.scale * t.rotation;
  // Through maps of the raw data: through the matrices' members, every store to a
  // residual made the compiler reload every pointer. The same Eigen expression, so the
  // same residuals to the bit.
  const Eigen::Vector3d v = t.translation;
  const double* xs = source.data();
  const double* ys = target.data();
  const double* ws = weights.data();
  double* out = residuals.data();
  const Eigen::Index n = source.cols();
  double sum = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Map<Eigen::Vector3d> r(out + 3 * i);
    r = A * Eigen::Map<const Eigen::Vector3d>(xs + 3 * i) + v - Eigen::Map<const Eigen::Vector3d>(ys + 3 * i);
    const double w2 = ws[i] * ws[i];
    if (w2 != 0.0) sum += w2 * r.squaredNorm();  // a missing landmark's NaN stays out
  }
  return sum;
}

FitResult fit(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
              const FitOptions& options, const std::vector<std::string>& names, RotationSolver solver) {
  FitResult result;
  result.moments = computeCheckedMoments(source, target, weights, names);
  const MomentSolution solution =
      solve(result.moments, options, [&] { return describeLandmarks(weights, names); }, solver);
  result.options = options;
  result.transform = solution.transform;
  result.reflection_corrected = solution.reflection_corrected;
  result.mirrored = solution.mirrored;
  result.used_svd = solution.used_svd;
  result.handedness = solution.handedness;
  result.names = names;
  result.weights = weights;
  const double total = result.moments.total_weight;
  result.rms = std::sqrt(computeResiduals(solution.transform, source, target, weights, result.residuals) / total);
  if (solution.rival) {
    // Both candidates' RMS from the data, as the fit's own.
    Eigen::Matrix3Xd scratch;
    HandednessDecision& decision = *result.handedness;
    const double rival_rms = std::sqrt(computeResiduals(*solution.rival, source, target, weights, scratch) / total);
    (decision.mirror_chosen ? decision.mirror_rms : decision.proper_rms) = result.rms;
    (decision.mirror_chosen ? decision.proper_rms : decision.mirror_rms) = rival_rms;
  }
  if (solution.mirrored) result.mirror_plane = options.mirror_plane;  // R = R_p M across it
  // Of R, or of its proper part R_p = R M for a mirror (M^2 = I): from the fast solver's
  // quaternion where it has one, else from the matrix. Only a fit needs them, not a fold.
  const Eigen::Matrix3d& R = solution.transform.rotation;
  result.helical_angles_deg =
      kDegreesPerRadian * (solution.proper_quaternion
                               ? helicalVector(*solution.proper_quaternion)
                               : helicalVector(solution.mirrored ? Eigen::Matrix3d(R * reflectionMatrix(options.mirror_plane)) : R));

  if (solution.reflection_corrected && options.reflection == ReflectionMode::Force) {
    // The mirrored specimen's own optimum is a reflection again: the data show no mirror.
    result.warnings.emplace_back(WarningCode::FitReflectionCorrected, fmt::format(
        "the forced mirror is not what the landmarks show: mirrored, the specimen's unconstrained optimum is a "
        "reflection again (det U det V = -1), and the eq. 24 correction kept det R = -1 (sigma3 = {:.3g}). If the "
        "specimen is the same side of the body as the subject, use --reflection forbid or allow",
        result.singularValues()(2)));
  } else if (solution.reflection_corrected) {
    result.warnings.emplace_back(WarningCode::FitReflectionCorrected, fmt::format(
        "the unconstrained optimum was a reflection (det U det V = -1); the eq. 24 correction was applied to keep "
        "det R = +1 (sigma3 = {:.3g}). If the specimen is the other side of the body, use --reflection allow or "
        "force",
        result.singularValues()(2)));
  }
  if (result.handedness && result.handedness->ratio() < options.handedness_warning_ratio) {
    const HandednessDecision& h = *result.handedness;
    result.warnings.emplace_back(WarningCode::FitHandednessWeak, fmt::format(
        "handedness is weakly determined: the best {} fit has RMS {:.4g} mm and the best {} fit {:.4g} mm "
        "(ratio {:.3g} < {:.3g}); consider --reflection force or forbid",
        h.mirror_chosen ? "mirrored" : "proper", std::min(h.proper_rms, h.mirror_rms),
        h.mirror_chosen ? "proper" : "mirrored", std::max(h.proper_rms, h.mirror_rms), h.ratio(),
        options.handedness_warning_ratio));
  }
  return result;
}

}  // namespace

MomentSolution detail::solveFromMoments(const CentredMoments& moments, const FitOptions& options,
                                        std::string_view context, RotationSolver solver) {
  return solve(moments, options, [context] { return std::string(context); }, solver);
}

FitResult detail::fitSimilarityWith(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                    const Eigen::VectorXd& weights, const FitOptions& options,
                                    const std::vector<std::string>& names, RotationSolver solver) {
  return fit(source, target, weights, options, names, solver);
}

void validateFitSizes(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
                      const std::vector<std::string>& names) {
  const Eigen::Index n = source.cols();
  if (target.cols() != n || weights.size() != n || (!names.empty() && static_cast<Eigen::Index>(names.size()) != n)) {
    throw InvalidArgumentError(fmt::format("fit inputs disagree in size: {} source points, {} target points, {} "
                                           "weights, {} names",
                                           n, target.cols(), weights.size(), names.size()));
  }
}

void validateFitInputs(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
                       const std::vector<std::string>& names) {
  validateFitSizes(source, target, weights, names);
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

Eigen::Vector3d FitResult::singularValues() const {
  // C M has the singular values of C: a reflection is orthogonal.
  return Eigen::JacobiSVD<Eigen::Matrix3d>(moments.cross_dispersion).singularValues();
}

std::string FitResult::landmarkName(Eigen::Index i) const { return osteoscale::landmarkName(names, i); }

LandmarkResidual FitResult::landmark(Eigen::Index i) const {
  return {landmarkName(i), weights(i), residuals.col(i), distance(i)};
}

FitResult fitSimilarity(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                        const Eigen::VectorXd& weights, const FitOptions& options,
                        const std::vector<std::string>& names) {
  return fit(source, target, weights, options, names, RotationSolver::Fast);
}

FitResult fitSimilarity(const LandmarkPairs& pairs, const FitOptions& options) {
  FitResult result = fitSimilarity(pairs.source, pairs.target, pairs.weights, options, pairs.names);
  result.unmatched = pairs.source_only;
  result.unmatched.insert(result.unmatched.end(), pairs.target_only.begin(), pairs.target_only.end());
  result.warnings.insert(result.warnings.end(), pairs.warnings.begin(), pairs.warnings.end());
  // Bones of two adults differ in size by far less than 2x (docs/units.md); the extent
  // check above names a unit mix-up when that is the cause.
  const double s = result.transform.scale;
  if (options.mode == FitMode::Similarity && (s < 0.5 || s > 2.0) && pairs.warnings.empty()) {
    const std::string mix_up = unitMixUp(s);
    result.warnings.emplace_back(WarningCode::FitScaleImplausible, fmt::format(
        "the scale s = {:.4g} lies outside [0.5, 2]{}: check the units of both landmark files (--source-units / "
        "--target-units, `units` in a study)",
        s, mix_up.empty() ? "" : fmt::format(", as between {}", mix_up)));
  }
  return result;
}

namespace {

/// The option names and their values, in the order the messages list them.
constexpr std::array<std::pair<std::string_view, ReflectionMode>, 3> kReflectionNames{
    {{"forbid", ReflectionMode::Forbid}, {"allow", ReflectionMode::Allow}, {"force", ReflectionMode::Force}}};
constexpr std::array<std::pair<std::string_view, MirrorPlane>, 3> kPlaneNames{
    {{"x", MirrorPlane::X}, {"y", MirrorPlane::Y}, {"z", MirrorPlane::Z}}};
constexpr std::array<std::pair<std::string_view, FitMode>, 2> kModeNames{
    {{"similarity", FitMode::Similarity}, {"rigid", FitMode::Rigid}}};

template <typename Value, std::size_t N>
Value parseName(std::string_view text, const std::array<std::pair<std::string_view, Value>, N>& names,
                std::string_view what) {
  const std::string lower = text::lowercase(text);
  std::string known;  // "a, b or c"
  for (std::size_t i = 0; i < N; ++i) {
    if (lower == names[i].first) return names[i].second;
    known += fmt::format("{}{}", i == 0 ? "" : (i + 1 == N ? " or " : ", "), names[i].first);
  }
  throw InvalidArgumentError(fmt::format("unknown {} '{}' (use {})", what, text, known));
}

template <typename Value, std::size_t N>
std::string_view nameOf(Value value, const std::array<std::pair<std::string_view, Value>, N>& names) noexcept {
  for (const auto& [name, v] : names) {
    if (v == value) return name;
  }
  return names[0].first;
}

}  // namespace

ReflectionMode parseReflectionMode(std::string_view text) { return parseName(text, kReflectionNames, "reflection mode"); }
MirrorPlane parseMirrorPlane(std::string_view text) { return parseName(text, kPlaneNames, "mirror plane"); }
FitMode parseFitMode(std::string_view text) { return parseName(text, kModeNames, "fit mode"); }
std::string_view reflectionModeName(ReflectionMode mode) noexcept { return nameOf(mode, kReflectionNames); }
std::string_view mirrorPlaneName(MirrorPlane plane) noexcept { return nameOf(plane, kPlaneNames); }
std::string_view fitModeName(FitMode mode) noexcept { return nameOf(mode, kModeNames); }

}  // namespace osteoscale
