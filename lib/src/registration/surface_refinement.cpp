// Surface refinement of a landmark fit (docs/registration.md): trimmed symmetric ICP
// whose every step is the weighted least-squares similarity of fit/ (Challis 1995, with
// the weights of eq. 30-32), on closest-point pairs in both directions plus the landmarks.

#include "osteoscale/registration/registration.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/fit/helical.h"

#include "icp.h"
#include "nearest_surface.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <exception>
#include <cmath>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

namespace osteoscale {

using namespace registration_detail;

namespace {

using registration_detail::NearestSurface;
using registration_detail::strideSample;

constexpr double kDegreesPerRadian = 180.0 / M_PI;

/// @p fit with @p transform in place of its own, and everything the transform decides
/// (residuals, RMS, helical angles) recomputed on its landmarks.
FitResult withTransform(const FitResult& fit, const SimilarityTransform& transform, const LandmarkPairs& pairs) {
  FitResult out = fit;
  out.transform = transform;
  double sum = 0.0;
  for (Eigen::Index i = 0; i < pairs.source.cols(); ++i) {
    out.residuals.col(i) = transform.apply(Eigen::Vector3d(pairs.source.col(i))) - pairs.target.col(i);
    const double w2 = pairs.weights(i) * pairs.weights(i);
    if (w2 > 0.0) sum += w2 * out.residuals.col(i).squaredNorm();
  }
  out.rms = std::sqrt(sum / out.moments.total_weight);
  const Eigen::Matrix3d proper =
      transform.determinant() < 0.0 ? Eigen::Matrix3d(transform.rotation * reflectionMatrix(fit.options.mirror_plane))
                                    : transform.rotation;
  out.helical_angles_deg = kDegreesPerRadian * helicalVector(proper);
  return out;
}

/// One Gauss-Newton step of the point-to-plane objective (docs/registration.md): each
/// surface pair k counts its distance along the subject's normal n_k, n_k . (T(x_k) - y_k),
/// and each landmark its full residual. The step A(p) = c + e^sigma Exp(omega) (p - c) + t
/// is linearised about the weighted centre c of the mapped points, where scale, rotation
/// and translation are least coupled. Its handedness is T's: Exp(omega) is a rotation.
/// std::nullopt when the 7 x 7 normal equations are singular (a plane, a sphere without
/// landmarks), so that the caller falls back on the closed-form point-to-point fit.
std::optional<SimilarityTransform> pointToPlaneStep(const SimilarityTransform& t, const Eigen::Matrix3Xd& x,
                                                    const Eigen::Matrix3Xd& y, const Eigen::Matrix3Xd& normals,
                                                    const Eigen::VectorXd& weights, Eigen::Index surface_pairs,
                                                    bool with_scale) {
  const Eigen::Matrix3Xd mapped = t.apply(x);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double total = 0.0;
  for (Eigen::Index k = 0; k < mapped.cols(); ++k) {
    centre += weights(k) * weights(k) * mapped.col(k);
    total += weights(k) * weights(k);
  }
  if (!(total > 0.0)) return std::nullopt;
  centre /= total;
  using Vector7d = Eigen::Matrix<double, 7, 1>;
  Eigen::Matrix<double, 7, 7> normal_matrix = Eigen::Matrix<double, 7, 7>::Zero();
  Vector7d gradient = Vector7d::Zero();
  const auto add = [&](const Eigen::Vector3d& d, const Eigen::Vector3d& direction, double residual, double w2) {
    Vector7d row;  // the derivative of direction . A(p) by (omega, sigma, t) at zero
    row << d.cross(direction), direction.dot(d), direction;
    normal_matrix.noalias() += w2 * row * row.transpose();
    gradient.noalias() += w2 * residual * row;
  };
  for (Eigen::Index k = 0; k < mapped.cols(); ++k) {
    const double w2 = weights(k) * weights(k);
    if (w2 == 0.0) continue;
    const Eigen::Vector3d d = mapped.col(k) - centre;
    const Eigen::Vector3d residual = mapped.col(k) - y.col(k);
    if (k < surface_pairs) {
      add(d, normals.col(k), normals.col(k).dot(residual), w2);
    } else {
      for (int axis = 0; axis < 3; ++axis) add(d, Eigen::Vector3d::Unit(axis), residual(axis), w2);
    }
  }
  if (!with_scale) {  // rigid: sigma stays 0
    normal_matrix.row(3).setZero();
    normal_matrix.col(3).setZero();
    normal_matrix(3, 3) = 1.0;
    gradient(3) = 0.0;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 7, 7>> eigen(normal_matrix);
  const double largest = eigen.eigenvalues().cwiseAbs().maxCoeff();
  if (!(eigen.eigenvalues().minCoeff() > 1e-12 * largest)) return std::nullopt;
  const Vector7d delta = -normal_matrix.ldlt().solve(gradient);
  const Eigen::Vector3d omega = delta.head<3>();
  const double angle = omega.norm();
  const Eigen::Matrix3d rotation =
      angle > 0.0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
  const double scale = std::exp(delta(3));
  SimilarityTransform out;
  out.scale = scale * t.scale;
  out.rotation = rotation * t.rotation;
  out.translation = scale * (rotation * (t.translation - centre)) + centre + delta.tail<3>();
  return out;
}

/// The closest-point pairs of one iteration under @p transform, in columns [0, n) of @p x
/// (specimen) and @p y (subject), with the subject's normal at each: first each of
/// @p from_source's specimen vertices with its closest subject point, then, on a second
/// core, each of @p from_target's subject vertices with its closest specimen point.
void closestPointPairs(const IcpProblem& p, const SimilarityTransform& transform,
                       const std::vector<Eigen::Index>& from_source, const std::vector<Eigen::Index>& from_target,
                       Eigen::Matrix3Xd& x, Eigen::Matrix3Xd& y, Eigen::Matrix3Xd& normals) {
  const SimilarityTransform inverse = transform.inverse();
  const auto forward_pairs = static_cast<Eigen::Index>(from_source.size());
  const auto backward = [&] {  // subject -> specimen, into the columns after the forward pairs
    for (std::size_t j = 0; j < from_target.size(); ++j) {
      const Eigen::Index k = forward_pairs + static_cast<Eigen::Index>(j);
      y.col(k) = p.target.vertices.col(from_target[j]);
      x.col(k) = p.source_surface.closest(inverse.apply(Eigen::Vector3d(y.col(k))));
      normals.col(k) = p.target_surface.vertexNormal(from_target[j]);
    }
  };
  std::optional<std::thread> second_core;
  if (p.pairs_on_two_cores) second_core.emplace(backward);
  for (Eigen::Index k = 0; k < forward_pairs; ++k) {  // specimen -> subject
    x.col(k) = p.source.vertices.col(from_source[static_cast<std::size_t>(k)]);
    Eigen::Index face = -1;
    y.col(k) = p.target_surface.closest(transform.apply(Eigen::Vector3d(x.col(k))), &face);
    normals.col(k) = face >= 0 ? p.target_surface.faceNormal(face) : Eigen::Vector3d::Zero();
  }
  if (second_core) {
    second_core->join();
  } else {
    backward();
  }
}

struct TrimmedPairs {
  double rms = 0.0;   ///< of the kept pairs' distances
  double kept = 0.0;  ///< how many were kept
};

/// Trims the @p n pairs of @p x and @p y under @p transform: only the nearest fraction
/// refine.trim counts, each kept pair weighing 1/sqrt(kept) (weights are squared in the
/// objective, eq. 30: the surface pairs together weigh 1), the others 0.
TrimmedPairs trimPairs(const IcpProblem& p, const SimilarityTransform& transform, const Eigen::Matrix3Xd& x,
                       const Eigen::Matrix3Xd& y, Eigen::Index n, Eigen::VectorXd& weights) {
  std::vector<double> distances(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    distances[static_cast<std::size_t>(i)] = (transform.apply(Eigen::Vector3d(x.col(i))) - y.col(i)).norm();
  }
  std::vector<double> sorted = distances;
  const auto keep = std::max<std::size_t>(3, static_cast<std::size_t>(p.refine.trim * static_cast<double>(n)));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(keep - 1), sorted.end());
  const double bound = sorted[keep - 1];
  TrimmedPairs trimmed;
  double sum2 = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double d = distances[static_cast<std::size_t>(i)];
    const bool inlier = d <= bound;
    weights(i) = inlier ? 1.0 : 0.0;
    trimmed.kept += inlier;
    sum2 += inlier ? d * d : 0.0;
  }
  for (Eigen::Index i = 0; i < n; ++i) weights(i) *= std::sqrt(1.0 / trimmed.kept);
  trimmed.rms = std::sqrt(sum2 / trimmed.kept);
  return trimmed;
}

/// The landmarks, in the columns after the @p n surface pairs: together they weigh
/// refine.landmark_weight, each in proportion to its own w^2.
void appendLandmarks(const IcpProblem& p, Eigen::Index n, Eigen::Matrix3Xd& x, Eigen::Matrix3Xd& y,
                     Eigen::VectorXd& weights) {
  for (Eigen::Index i = 0; i < p.pairs.source.cols(); ++i) {
    x.col(n + i) = p.pairs.source.col(i);
    y.col(n + i) = p.pairs.target.col(i);
    weights(n + i) = p.landmark_weight_sum > 0.0
                         ? p.pairs.weights(i) * std::sqrt(p.refine.landmark_weight / p.landmark_weight_sum)
                         : 0.0;
  }
}

}  // namespace

namespace registration_detail {

/// ICP on @p c from its transform, through levels [@p first_level, @p end_level), with
/// its handedness fixed by c.options (Forbid: proper; Force: the mirror across
/// options.mirror_plane).
void refineCandidate(Candidate& c, int first_level, int end_level, const IcpProblem& p) {
  struct Level {
    std::size_t samples;
    bool point_to_plane;
  };
  const std::size_t samples = p.refine.samples;
  const std::array<Level, kLevels> levels = {Level{samples / 16, true}, Level{samples / 4, true}, Level{samples, true},
                                              Level{samples, false}};
  const Eigen::Index landmarks = p.pairs.source.cols();
  for (int level = first_level; level < end_level; ++level) {
    const auto& [level_samples, point_to_plane] = levels[static_cast<std::size_t>(level)];
    c.converged = false;
    // Each side's samples are queried on the other side's surface in the Z-order of the
    // querying mesh, so that one query lands near the last, on faces still in the cache.
    const std::vector<Eigen::Index> from_source =
        p.source_surface.inZOrder(strideSample(p.source.vertexCount(), level_samples));
    const std::vector<Eigen::Index> from_target =
        p.target_surface.inZOrder(strideSample(p.target.vertexCount(), level_samples));
    const auto n = static_cast<Eigen::Index>(from_source.size() + from_target.size());
    Eigen::Matrix3Xd x(3, n + landmarks), y(3, n + landmarks), normals(3, n);
    Eigen::VectorXd weights(n + landmarks);
    appendLandmarks(p, n, x, y, weights);
    double previous = std::numeric_limits<double>::infinity();
    for (int iteration = 0; iteration < p.refine.max_iterations; ++iteration) {
      closestPointPairs(p, c.transform, from_source, from_target, x, y, normals);
      const TrimmedPairs trimmed = trimPairs(p, c.transform, x, y, n, weights);
      c.trimmed_rms = trimmed.rms;
      c.inlier_fraction = trimmed.kept / static_cast<double>(n);
      ++c.iterations;
      // Relative, and absolute at round-off, where an exact copy's RMS only jitters.
      if (std::abs(previous - trimmed.rms) <= p.refine.tolerance * trimmed.rms + p.round_off) {
        c.converged = true;
        break;
      }
      previous = trimmed.rms;
      const std::optional<SimilarityTransform> step =
          point_to_plane ? pointToPlaneStep(c.transform, x, y, normals, weights, n, c.options.mode != FitMode::Rigid)
                         : std::nullopt;
      c.transform = step ? *step : fitSimilarity(x, y, weights, c.options).transform;
      if (!(c.transform.scale > 0.5 * c.start.scale && c.transform.scale < 2.0 * c.start.scale)) {
        c.diverged = fmt::format(
            "the surface refinement diverged: its scale ran from {:.4g} (the landmark fit's) to {:.4g}; the meshes may "
            "not be of the same bone, or the landmark fit may be far off",
            c.start.scale, c.transform.scale);
        return;
      }
    }
  }
}

void refineOnTwoCores(std::vector<Candidate>& poses, int first_level, int end_level, const IcpProblem& p) {
  IcpProblem one_core = p;
  one_core.pairs_on_two_cores = false;
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  std::mutex failure_lock;
  const auto work = [&] {
    for (std::size_t k = next++; k < poses.size(); k = next++) {
      try {
        refineCandidate(poses[k], first_level, end_level, one_core);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(failure_lock);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  std::thread second_core(work);
  work();
  second_core.join();
  if (failure) std::rethrow_exception(failure);
}

/// The exact symmetric distance between @p transform applied to the source surface and
/// the target surface, without mapping the source mesh: a similarity maps closest points
/// to closest points, so a target vertex y's distance to T(source) is s times the
/// distance of T^-1(y) to the source. Each direction's KD-tree is built once for all the
/// calls of a refinement, and the two directions run on two cores.
SurfaceDistance mappedSurfaceDistance(const NearestSurface& source, const NearestSurface& target,
                                      const SimilarityTransform& transform, std::size_t vertex_limit) {
  const SimilarityTransform inverse = transform.inverse();
  const Eigen::Matrix3Xd& source_vertices = source.mesh().vertices;
  const Eigen::Matrix3Xd& target_vertices = target.mesh().vertices;
  // Every vertex, or every k-th in Z-order of a mesh above the limit: queries in that
  // order still land near the previous one.
  const auto strideOf = [vertex_limit](std::size_t vertices) {
    return std::max<std::size_t>(1, (vertices + vertex_limit - 1) / std::max<std::size_t>(vertex_limit, 1));
  };
  const std::size_t source_stride = strideOf(source.vertexZOrder().size());
  const std::size_t target_stride = strideOf(target.vertexZOrder().size());
  std::vector<double> forward((source.vertexZOrder().size() + source_stride - 1) / source_stride);
  std::vector<double> backward((target.vertexZOrder().size() + target_stride - 1) / target_stride);
  std::thread second_core([&] {
    std::uint32_t hint = NearestSurface::kNoRecord;
    for (std::size_t k = 0; k < backward.size(); ++k) {
      const std::uint32_t v = target.vertexZOrder()[k * target_stride];
      const Eigen::Vector3d q = inverse.apply(Eigen::Vector3d(target_vertices.col(static_cast<Eigen::Index>(v))));
      // Every vertex: in vertex order, as the sums below have always been taken.
      backward[target_stride == 1 ? v : k] = transform.scale * (source.exactClosest(q, &hint) - q).norm();
    }
  });
  std::uint32_t hint = NearestSurface::kNoRecord;
  for (std::size_t k = 0; k < forward.size(); ++k) {
    const std::uint32_t v = source.vertexZOrder()[k * source_stride];
    const Eigen::Vector3d p = transform.apply(Eigen::Vector3d(source_vertices.col(static_cast<Eigen::Index>(v))));
    forward[source_stride == 1 ? v : k] = (target.exactClosest(p, &hint) - p).norm();
  }
  second_core.join();
  SurfaceDistance d;
  d.vertices = static_cast<std::size_t>(source_vertices.cols() + target_vertices.cols());
  d.measured = forward.size() + backward.size();
  for (const std::vector<double>* direction : {&forward, &backward}) {
    double sum = 0.0, sum2 = 0.0;
    for (const double distance : *direction) {
      sum += distance;
      sum2 += distance * distance;
    }
    const auto count = static_cast<double>(std::max<std::size_t>(1, direction->size()));
    d.mean += 0.5 * sum / count;
    d.rms += 0.5 * std::sqrt(sum2 / count);
  }
  std::vector<double> all = std::move(forward);
  all.insert(all.end(), backward.begin(), backward.end());
  if (!all.empty()) {
    const auto p95 = all.begin() + static_cast<std::ptrdiff_t>(
                                       std::min(all.size() - 1, static_cast<std::size_t>(0.95 * static_cast<double>(all.size()))));
    std::nth_element(all.begin(), p95, all.end());
    d.p95 = *p95;
    d.max = *std::max_element(p95, all.end());
  }
  return d;
}

}  // namespace registration_detail

SurfaceDistance symmetricSurfaceDistance(const TriangleMesh& a, const TriangleMesh& b, std::size_t vertex_limit) {
  return mappedSurfaceDistance(NearestSurface(a), NearestSurface(b), SimilarityTransform{}, vertex_limit);
}

namespace {

void checkRefinementInputs(const TriangleMesh& source, const TriangleMesh& target, const SurfaceRefinementOptions& options) {
  for (const TriangleMesh* mesh : {&source, &target}) {
    if (mesh->faceCount() == 0 || mesh->vertexCount() < 3) {
      throw InvalidArgumentError(fmt::format("mesh '{}' has no faces to refine a fit on", mesh->origin));
    }
  }
  if (!(options.trim > 0.0 && options.trim <= 1.0)) {
    throw InvalidArgumentError(fmt::format("trim {} must lie in (0, 1]", options.trim));
  }
  if (!(options.landmark_weight >= 0.0) || !std::isfinite(options.landmark_weight)) {
    throw InvalidArgumentError(fmt::format("landmark weight {} must be finite and not negative", options.landmark_weight));
  }
}

/// After the landmark fit the bones should lie on each other; if most of the subject is
/// far from the mapped specimen, the fit or the meshes are wrong and ICP would wander.
void checkOverlap(const SurfaceDistance& before, const TriangleMesh& source, const TriangleMesh& target) {
  const Eigen::Vector3d extent = target.extent();
  if (before.mean > 0.2 * extent.norm()) {
    throw InvalidArgumentError(fmt::format(
        "the meshes do not overlap after the landmark fit: their mean distance is {:.1f} mm, {:.0f} % of the subject "
        "mesh's {:.0f} mm extent; check that '{}' and '{}' are the bones the landmarks were picked on, in one unit",
        before.mean, 100.0 * before.mean / extent.norm(), extent.norm(), source.origin, target.origin));
  }
}

/// Each handedness the fit allows, started from its own landmark fit (@p landmark_fit
/// where the handedness is fixed).
std::vector<Candidate> handednessCandidates(const LandmarkPairs& pairs, const FitOptions& fit_options,
                                            const SimilarityTransform& landmark_fit) {
  const auto candidate = [&](Handedness handedness, const SimilarityTransform* start) {
    Candidate c;
    c.handedness = handedness;
    c.options = fit_options;
    c.options.reflection = handedness == Handedness::Mirror ? ReflectionMode::Force : ReflectionMode::Forbid;
    c.start = start != nullptr ? *start : fitSimilarity(pairs, c.options).transform;
    c.transform = c.start;
    return c;
  };
  if (fit_options.reflection == ReflectionMode::Allow) {
    return {candidate(Handedness::Proper, nullptr), candidate(Handedness::Mirror, nullptr)};
  }
  return {candidate(fit_options.reflection == ReflectionMode::Force ? Handedness::Mirror : Handedness::Proper,
                    &landmark_fit)};
}

/// Both handednesses through the coarse levels. When one is then decisively worse (its
/// trimmed RMS, over the same samples, above kDecisiveRatio times the other's), it is not
/// refined further: the finer levels only polish, and would not close such a gap. It
/// still gets its exact distance in refineAndChoose().
void refineCoarse(std::vector<Candidate>& candidates, const IcpProblem& problem) {
  for (Candidate& c : candidates) refineCandidate(c, 0, kCoarseLevels, problem);
  if (candidates.size() == 2 && candidates[0].diverged.empty() && candidates[1].diverged.empty()) {
    Candidate& worse = candidates[0].trimmed_rms > candidates[1].trimmed_rms ? candidates[0] : candidates[1];
    const Candidate& better = &worse == &candidates[0] ? candidates[1] : candidates[0];
    worse.stopped_coarse = worse.trimmed_rms > kDecisiveRatio * better.trimmed_rms;
  }
}

/// The candidate with the smallest exact symmetric mean distance after the fine levels,
/// and that distance: exact distances decide, since on a coarse mesh (a few hundred
/// vertices) the refinement's closest points are only upper bounds. Records each
/// handedness's distance in @p result.
/// @throws InvalidArgumentError when every candidate diverged
std::pair<Candidate, SurfaceDistance> refineAndChoose(std::vector<Candidate>& candidates, const IcpProblem& problem,
                                                       SurfaceRefinement& result) {
  std::optional<std::size_t> kept;
  bool dropped = false;  // a candidate that ran away
  SurfaceDistance after;
  after.mean = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    Candidate& c = candidates[k];
    if (c.diverged.empty() && !c.stopped_coarse) refineCandidate(c, kCoarseLevels, kLevels, problem);
    if (!c.diverged.empty()) {
      // In allow mode the wrong handedness may well run away; only when every candidate
      // does is there no refinement.
      if (candidates.size() == 1 || dropped) throw InvalidArgumentError(c.diverged);
      dropped = true;
      result.warnings.emplace_back(WarningCode::RefinementCandidateDropped,
                                   fmt::format("the {} candidate was dropped: {}", handednessName(c.handedness), c.diverged));
      continue;
    }
    const SurfaceDistance distance =
        mappedSurfaceDistance(problem.source_surface, problem.target_surface, c.transform);
    if (candidates.size() == 2) {
      (c.handedness == Handedness::Mirror ? result.mirror_mean_distance : result.proper_mean_distance) = distance.mean;
      if (c.stopped_coarse) result.stopped_coarse = c.handedness;
    }
    if (distance.mean < after.mean) {
      after = distance;
      kept = k;
    }
  }
  if (!kept) return {candidates.front(), after};  // no finite distance: the landmark fit stays
  Candidate chosen = candidates[*kept];
  if (chosen.stopped_coarse) {
    // The coarse levels misjudged it after all (its exact distance is the smaller): it is
    // refined in full, as when no candidate is stopped. Should that run away, it stays as
    // the coarse levels left it, whose distance was measured.
    Candidate refined = chosen;
    refineCandidate(refined, kCoarseLevels, kLevels, problem);
    if (refined.diverged.empty()) {
      chosen = refined;
      after = mappedSurfaceDistance(problem.source_surface, problem.target_surface, chosen.transform);
      (chosen.handedness == Handedness::Mirror ? result.mirror_mean_distance : result.proper_mean_distance) = after.mean;
    }
    result.stopped_coarse.reset();
  }
  return {chosen, after};
}

/// Which landmarks the surfaces disagree with: each one's distance from where the refined
/// fit puts it, flagged beyond inconsistent_factor times the median (and
/// inconsistent_min).
void flagInconsistentLandmarks(SurfaceRefinement& result, const LandmarkPairs& pairs,
                               const SurfaceRefinementOptions& options) {
  std::vector<double> used;
  for (Eigen::Index i = 0; i < pairs.source.cols(); ++i) {
    const bool weighted = pairs.weights(i) > 0.0;
    result.discrepancy.push_back(weighted ? result.fit.residuals.col(i).norm()
                                          : std::numeric_limits<double>::quiet_NaN());
    if (weighted) used.push_back(result.discrepancy.back());
  }
  const double threshold = std::max(options.inconsistent_factor * median(used), options.inconsistent_min);
  for (std::size_t i = 0; i < result.discrepancy.size(); ++i) {
    const bool inconsistent = result.discrepancy[i] > threshold;
    result.inconsistent.push_back(inconsistent);
    if (inconsistent) {
      result.warnings.emplace_back(WarningCode::RefinementLandmarkInconsistent, fmt::format(
          "landmark '{}' lies {:.1f} mm from where the surface fit puts it (> {:.1f} mm, {:g} x the median): re-pick "
          "it, or give it weight 0",
          pairs.names[i], result.discrepancy[i], threshold, options.inconsistent_factor));
    }
  }
}

}  // namespace

SurfaceRefinement refineBySurface(const LandmarkPairs& pairs, const TriangleMesh& source, const TriangleMesh& target,
                                  const FitOptions& fit_options, const SurfaceRefinementOptions& options) {
  checkRefinementInputs(source, target, options);
  SurfaceRefinement result;
  result.landmark_fit = fitSimilarity(pairs, fit_options);
  const FitResult& start = result.landmark_fit;
  // The two meshes' search structures are built on two cores.
  std::optional<NearestSurface> target_built;
  std::thread second_core([&] { target_built.emplace(target); });
  const NearestSurface source_surface(source);
  second_core.join();
  const NearestSurface& target_surface = *target_built;
  result.before = mappedSurfaceDistance(source_surface, target_surface, start.transform);
  checkOverlap(result.before, source, target);
  double landmark_weight_sum = 0.0;
  for (Eigen::Index i = 0; i < pairs.source.cols(); ++i) landmark_weight_sum += pairs.weights(i) * pairs.weights(i);
  const double round_off = 1e-12 * target.extent().norm();
  const IcpProblem problem{pairs, source, target, source_surface, target_surface, options, landmark_weight_sum, round_off};
  std::vector<Candidate> candidates = handednessCandidates(pairs, fit_options, start.transform);
  refineCoarse(candidates, problem);
  const auto [kept, after] = refineAndChoose(candidates, problem, result);
  result.iterations = kept.iterations;
  result.converged = kept.converged;
  result.inlier_fraction = kept.inlier_fraction;
  if (after.mean < result.before.mean) {
    result.fit = withTransform(start, kept.transform, pairs);
    result.fit.mirrored = kept.transform.determinant() < 0.0;
    result.after = after;
  } else {
    result.fit = start;
    result.after = result.before;
    result.converged = false;
    result.warnings.emplace_back(WarningCode::RefinementNoGain, fmt::format(
        "the surface refinement did not bring the meshes closer than the landmark fit ({:.3f} mm); the landmark fit is "
        "kept",
        result.before.mean));
  }
  flagInconsistentLandmarks(result, pairs, options);
  return result;
}

LandmarkPairs surfaceCorrespondences(const SurfaceRefinement& refinement, const TriangleMesh& source,
                                     const TriangleMesh& target, std::size_t count) {
  const SimilarityTransform t = refinement.fit.transform;
  return surfaceCorrespondences(pointMapOf(t), source, target, count);
}

LandmarkPairs surfaceCorrespondences(const PointMap& map, const TriangleMesh& source, const TriangleMesh& target,
                                     std::size_t count) {
  return CorrespondenceSearch(target).pairs(map, source, count);
}

CorrespondenceSearch::CorrespondenceSearch(const TriangleMesh& target)
    : target_(std::make_unique<const NearestSurface>(target)) {}

CorrespondenceSearch::~CorrespondenceSearch() = default;

LandmarkPairs CorrespondenceSearch::pairs(const PointMap& map, const TriangleMesh& source, std::size_t count) const {
  const NearestSurface& target_surface = *target_;
  const std::vector<Eigen::Index> picked = strideSample(source.vertexCount(), count);
  std::vector<std::pair<double, Eigen::Index>> by_distance;
  Eigen::Matrix3Xd samples(3, static_cast<Eigen::Index>(picked.size()));
  for (std::size_t k = 0; k < picked.size(); ++k) samples.col(static_cast<Eigen::Index>(k)) = source.vertices.col(picked[k]);
  const Eigen::Matrix3Xd mapped = map(samples);
  Eigen::Matrix3Xd closest(3, static_cast<Eigen::Index>(picked.size()));
  for (std::size_t k = 0; k < picked.size(); ++k) {
    const Eigen::Vector3d p = mapped.col(static_cast<Eigen::Index>(k));
    closest.col(static_cast<Eigen::Index>(k)) = target_surface.exactClosest(p);
    by_distance.emplace_back((closest.col(static_cast<Eigen::Index>(k)) - p).norm(), static_cast<Eigen::Index>(k));
  }
  std::sort(by_distance.begin(), by_distance.end());
  by_distance.resize(static_cast<std::size_t>(0.9 * static_cast<double>(by_distance.size())));
  std::sort(by_distance.begin(), by_distance.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
  LandmarkPairs pairs;
  const auto n = static_cast<Eigen::Index>(by_distance.size());
  pairs.source.resize(3, n);
  pairs.target.resize(3, n);
  pairs.weights = Eigen::VectorXd::Ones(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index k = by_distance[static_cast<std::size_t>(i)].second;
    pairs.source.col(i) = source.vertices.col(picked[static_cast<std::size_t>(k)]);
    pairs.target.col(i) = closest.col(k);
    pairs.names.push_back(fmt::format("surface{}", i + 1));
  }
  return pairs;
}

}  // namespace osteoscale
