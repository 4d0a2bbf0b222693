// Surface refinement of a landmark fit (docs/registration.md): trimmed symmetric ICP
// whose every step is the weighted least-squares similarity of fit/ (Challis 1995, with
// the weights of eq. 30-32), on closest-point pairs in both directions plus the landmarks.

#include "osteoscale/registration/registration.h"

#include "osteoscale/core/error.h"
#include "osteoscale/fit/helical.h"

#include "nearest_surface.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <thread>

namespace osteoscale {

namespace {

using registration_detail::NearestSurface;

constexpr double kDegreesPerRadian = 180.0 / M_PI;

/// Every k-th vertex, so that about @p count are taken: deterministic, and spread over
/// the surface as the vertex order is.
std::vector<Eigen::Index> strideSample(Eigen::Index vertices, std::size_t count) {
  std::vector<Eigen::Index> picked;
  const auto stride = std::max<Eigen::Index>(1, vertices / static_cast<Eigen::Index>(std::max<std::size_t>(count, 1)));
  for (Eigen::Index v = 0; v < vertices; v += stride) picked.push_back(v);
  return picked;
}

double median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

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

struct Candidate {
  SimilarityTransform transform;
  int iterations = 0;
  bool converged = false;
  double inlier_fraction = 0.0;
  double trimmed_rms = 0.0;  ///< at the last iteration
  bool stopped_coarse = false;  ///< settled by the coarse levels (see refineBySurface)
  std::string diverged;  ///< why the refinement ran away, when it did
};

/// The coarse-to-fine levels (docs/registration.md): the first kCoarseLevels use 1/16 and
/// 1/4 of the samples.
constexpr int kLevels = 4;
constexpr int kCoarseLevels = 2;

/// ICP on @p c, started from @p start, through levels [@p first_level, @p end_level), with
/// its handedness fixed by @p options (Forbid: proper; Force: the mirror across
/// options.mirror_plane).
void refineCandidate(Candidate& c, int first_level, int end_level, const LandmarkPairs& pairs,
                     const TriangleMesh& source, const TriangleMesh& target, const NearestSurface& source_surface,
                     const NearestSurface& target_surface, const SimilarityTransform& start,
                     const FitOptions& options, const SurfaceRefinementOptions& refine) {
  const Eigen::Index landmarks = pairs.source.cols();
  double landmark_weight_sum = 0.0;
  for (Eigen::Index i = 0; i < landmarks; ++i) landmark_weight_sum += pairs.weights(i) * pairs.weights(i);
  const double round_off =
      1e-12 * (target.vertices.rowwise().maxCoeff() - target.vertices.rowwise().minCoeff()).norm();
  struct Level {
    std::size_t samples;
    bool point_to_plane;
  };
  const std::array<Level, kLevels> levels = {Level{refine.samples / 16, true}, Level{refine.samples / 4, true},
                                              Level{refine.samples, true}, Level{refine.samples, false}};
  for (int level = first_level; level < end_level; ++level) {
    const auto& [samples, point_to_plane] = levels[static_cast<std::size_t>(level)];
    c.converged = false;
    // Each side's samples are queried on the other side's surface in the Z-order of the
    // querying mesh, so that one query lands near the last, on faces still in the cache.
    const std::vector<Eigen::Index> from_source = source_surface.inZOrder(strideSample(source.vertexCount(), samples));
    const std::vector<Eigen::Index> from_target = target_surface.inZOrder(strideSample(target.vertexCount(), samples));
    const auto n = static_cast<Eigen::Index>(from_source.size() + from_target.size());
    Eigen::Matrix3Xd x(3, n + landmarks), y(3, n + landmarks), normals(3, n);
    Eigen::VectorXd weights(n + landmarks);
    std::vector<double> distances(static_cast<std::size_t>(n));
    double previous = std::numeric_limits<double>::infinity();
    for (int iteration = 0; iteration < refine.max_iterations; ++iteration) {
      const SimilarityTransform inverse = c.transform.inverse();
      const auto forward_pairs = static_cast<Eigen::Index>(from_source.size());
      std::thread second_core([&] {  // subject -> specimen, into the columns after the forward pairs
        for (std::size_t j = 0; j < from_target.size(); ++j) {
          const Eigen::Index k = forward_pairs + static_cast<Eigen::Index>(j);
          y.col(k) = target.vertices.col(from_target[j]);
          x.col(k) = source_surface.closest(inverse.apply(Eigen::Vector3d(y.col(k))));
          normals.col(k) = target_surface.vertexNormal(from_target[j]);
        }
      });
      for (Eigen::Index k = 0; k < forward_pairs; ++k) {  // specimen -> subject
        x.col(k) = source.vertices.col(from_source[static_cast<std::size_t>(k)]);
        Eigen::Index face = -1;
        y.col(k) = target_surface.closest(c.transform.apply(Eigen::Vector3d(x.col(k))), &face);
        normals.col(k) = face >= 0 ? target_surface.faceNormal(face) : Eigen::Vector3d::Zero();
      }
      second_core.join();
      for (Eigen::Index i = 0; i < n; ++i) {
        distances[static_cast<std::size_t>(i)] = (c.transform.apply(Eigen::Vector3d(x.col(i))) - y.col(i)).norm();
      }
      // Trimmed: only the nearest fraction of the pairs count.
      std::vector<double> sorted = distances;
      const auto keep = std::max<std::size_t>(3, static_cast<std::size_t>(refine.trim * static_cast<double>(n)));
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(keep - 1), sorted.end());
      const double bound = sorted[keep - 1];
      double kept = 0.0, sum2 = 0.0;
      for (Eigen::Index i = 0; i < n; ++i) {
        const double d = distances[static_cast<std::size_t>(i)];
        const bool inlier = d <= bound;
        weights(i) = inlier ? 1.0 : 0.0;
        kept += inlier;
        sum2 += inlier ? d * d : 0.0;
      }
      // Weights are squared in the objective (eq. 30): the surface pairs together weigh
      // 1, the landmarks together landmark_weight.
      for (Eigen::Index i = 0; i < n; ++i) weights(i) *= std::sqrt(1.0 / kept);
      for (Eigen::Index i = 0; i < landmarks; ++i) {
        x.col(n + i) = pairs.source.col(i);
        y.col(n + i) = pairs.target.col(i);
        weights(n + i) = landmark_weight_sum > 0.0
                             ? pairs.weights(i) * std::sqrt(refine.landmark_weight / landmark_weight_sum)
                             : 0.0;
      }
      const double rms = std::sqrt(sum2 / kept);
      c.trimmed_rms = rms;
      c.inlier_fraction = kept / static_cast<double>(n);
      ++c.iterations;
      // Relative, and absolute at round-off, where an exact copy's RMS only jitters.
      if (std::abs(previous - rms) <= refine.tolerance * rms + round_off) {
        c.converged = true;
        break;
      }
      previous = rms;
      const std::optional<SimilarityTransform> step =
          point_to_plane ? pointToPlaneStep(c.transform, x, y, normals, weights, n, options.mode != FitMode::Rigid)
                         : std::nullopt;
      c.transform = step ? *step : fitSimilarity(x, y, weights, options).transform;
      if (!(c.transform.scale > 0.5 * start.scale && c.transform.scale < 2.0 * start.scale)) {
        c.diverged = fmt::format(
            "the surface refinement diverged: its scale ran from {:.4g} (the landmark fit's) to {:.4g}; the meshes may "
            "not be of the same bone, or the landmark fit may be far off",
            start.scale, c.transform.scale);
        return;
      }
    }
  }
}

}  // namespace

namespace {

/// The exact symmetric distance between @p transform applied to the source surface and
/// the target surface, without mapping the source mesh: a similarity maps closest points
/// to closest points, so a target vertex y's distance to T(source) is s times the
/// distance of T^-1(y) to the source. Each direction's KD-tree is built once for all the
/// calls of a refinement, and the two directions run on two cores.
SurfaceDistance mappedSurfaceDistance(const NearestSurface& source, const NearestSurface& target,
                                      const SimilarityTransform& transform,
                                      std::size_t vertex_limit = kExactDistanceVertices) {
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

}  // namespace

SurfaceDistance symmetricSurfaceDistance(const TriangleMesh& a, const TriangleMesh& b, std::size_t vertex_limit) {
  return mappedSurfaceDistance(NearestSurface(a), NearestSurface(b), SimilarityTransform{}, vertex_limit);
}

SurfaceRefinement refineBySurface(const LandmarkPairs& pairs, const TriangleMesh& source, const TriangleMesh& target,
                                  const FitOptions& fit_options, const SurfaceRefinementOptions& options) {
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
  SurfaceRefinement result;
  result.landmark_fit = fitSimilarity(pairs, fit_options);
  const FitResult& start = result.landmark_fit;
  // The two meshes' search structures are built on two cores.
  std::optional<NearestSurface> target_built;
  std::thread second_core([&] { target_built.emplace(target); });
  const NearestSurface source_surface(source);
  second_core.join();
  const NearestSurface& target_surface = *target_built;
  // After the landmark fit the bones should lie on each other; if most of the subject is
  // far from the mapped specimen, the fit or the meshes are wrong and ICP would wander.
  const Eigen::Vector3d extent = target.vertices.rowwise().maxCoeff() - target.vertices.rowwise().minCoeff();
  result.before = mappedSurfaceDistance(source_surface, target_surface, start.transform);
  const double start_mean = result.before.mean;
  if (start_mean > 0.2 * extent.norm()) {
    throw InvalidArgumentError(fmt::format(
        "the meshes do not overlap after the landmark fit: their mean distance is {:.1f} mm, {:.0f} % of the subject "
        "mesh's {:.0f} mm extent; check that '{}' and '{}' are the bones the landmarks were picked on, in one unit",
        start_mean, 100.0 * start_mean / extent.norm(), extent.norm(), source.origin, target.origin));
  }
  // Each handedness the fit allows, refined from its own landmark fit.
  std::vector<std::pair<FitOptions, SimilarityTransform>> starts;
  FitOptions proper = fit_options, mirror = fit_options;
  proper.reflection = ReflectionMode::Forbid;
  mirror.reflection = ReflectionMode::Force;
  if (fit_options.reflection == ReflectionMode::Allow) {
    starts.emplace_back(proper, fitSimilarity(pairs, proper).transform);
    starts.emplace_back(mirror, fitSimilarity(pairs, mirror).transform);
  } else {
    starts.emplace_back(fit_options.reflection == ReflectionMode::Force ? mirror : proper, start.transform);
  }
  // Both handednesses through the coarse levels. When one is then decisively worse (its
  // trimmed RMS, over the same samples, above kDecisiveRatio times the other's), it is not
  // refined further: the finer levels only polish, and would not close such a gap. It
  // still gets its exact distance below. On the Visible Human pair this saves the proper
  // candidate's 0.3 s of fine levels.
  constexpr double kDecisiveRatio = 1.5;
  std::vector<Candidate> candidates(starts.size());
  for (std::size_t k = 0; k < starts.size(); ++k) {
    candidates[k].transform = starts[k].second;
    refineCandidate(candidates[k], 0, kCoarseLevels, pairs, source, target, source_surface, target_surface,
                    starts[k].second, starts[k].first, options);
  }
  if (candidates.size() == 2 && candidates[0].diverged.empty() && candidates[1].diverged.empty()) {
    Candidate& worse = candidates[0].trimmed_rms > candidates[1].trimmed_rms ? candidates[0] : candidates[1];
    const Candidate& better = &worse == &candidates[0] ? candidates[1] : candidates[0];
    worse.stopped_coarse = worse.trimmed_rms > kDecisiveRatio * better.trimmed_rms;
  }
  Candidate kept;
  std::size_t kept_start = 0;
  std::string diverged;
  SurfaceDistance after;
  after.mean = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < starts.size(); ++k) {
    Candidate& c = candidates[k];
    const FitOptions& candidate_options = starts[k].first;
    if (c.diverged.empty() && !c.stopped_coarse) {
      refineCandidate(c, kCoarseLevels, kLevels, pairs, source, target, source_surface, target_surface,
                      starts[k].second, candidate_options, options);
    }
    const char* handedness = candidate_options.reflection == ReflectionMode::Force ? "mirror" : "proper";
    if (!c.diverged.empty()) {
      // In allow mode the wrong handedness may well run away; only when every candidate
      // does is there no refinement.
      if (starts.size() == 1 || !diverged.empty()) throw InvalidArgumentError(c.diverged);
      diverged = c.diverged;
      result.warnings.push_back(fmt::format("the {} candidate was dropped: {}", handedness, c.diverged));
      continue;
    }
    // Exact distances decide and are reported: on a coarse mesh (a few hundred vertices)
    // the refinement's closest points are only upper bounds.
    const SurfaceDistance distance = mappedSurfaceDistance(source_surface, target_surface, c.transform);
    if (starts.size() == 2) {
      (std::string_view(handedness) == "mirror" ? result.mirror_mean_distance : result.proper_mean_distance) =
          distance.mean;
      if (c.stopped_coarse) result.stopped_coarse = handedness;
    }
    if (distance.mean < after.mean) {
      after = distance;
      kept = c;
      kept_start = k;
    }
  }
  if (kept.stopped_coarse) {
    // The coarse levels misjudged it after all (its exact distance is the smaller): it is
    // refined in full, as when no candidate is stopped.
    refineCandidate(kept, kCoarseLevels, kLevels, pairs, source, target, source_surface, target_surface,
                    starts[kept_start].second, starts[kept_start].first, options);
    if (kept.diverged.empty()) {
      after = mappedSurfaceDistance(source_surface, target_surface, kept.transform);
      (kept.transform.determinant() < 0.0 ? result.mirror_mean_distance : result.proper_mean_distance) = after.mean;
    }
    result.stopped_coarse.clear();
  }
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
    result.warnings.push_back(fmt::format(
        "the surface refinement did not bring the meshes closer than the landmark fit ({:.3f} mm); the landmark fit is "
        "kept",
        result.before.mean));
  }
  // Which landmarks the surfaces disagree with.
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
      result.warnings.push_back(fmt::format(
          "landmark '{}' lies {:.1f} mm from where the surface fit puts it (> {:.1f} mm, {:g} x the median): re-pick "
          "it, or give it weight 0",
          pairs.names[i], result.discrepancy[i], threshold, options.inconsistent_factor));
    }
  }
  return result;
}

LandmarkPairs surfaceCorrespondences(const SurfaceRefinement& refinement, const TriangleMesh& source,
                                     const TriangleMesh& target, std::size_t count) {
  const NearestSurface target_surface(target);
  const SimilarityTransform& t = refinement.fit.transform;
  const std::vector<Eigen::Index> picked = strideSample(source.vertexCount(), count);
  std::vector<std::pair<double, Eigen::Index>> by_distance;
  Eigen::Matrix3Xd closest(3, static_cast<Eigen::Index>(picked.size()));
  for (std::size_t k = 0; k < picked.size(); ++k) {
    const Eigen::Vector3d p = t.apply(Eigen::Vector3d(source.vertices.col(picked[k])));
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

namespace osteoscale {

namespace {

}  // namespace

nlohmann::json surfaceDistanceJson(const SurfaceDistance& d) {
  nlohmann::json json = {{"mean", d.mean}, {"rms", d.rms}, {"p95", d.p95}, {"max", d.max}};
  if (d.sampled()) json["sampled"] = {{"measured_vertices", d.measured}, {"vertices", d.vertices}};
  return json;
}

namespace {

nlohmann::json finiteOrNull(double value) { return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr); }

}  // namespace

void addSurfaceRefinement(nlohmann::json& fit_json, const SurfaceRefinement& refinement) {
  nlohmann::json surface = {{"before", surfaceDistanceJson(refinement.before)},
                            {"after", surfaceDistanceJson(refinement.after)},
                            {"iterations", refinement.iterations},
                            {"converged", refinement.converged},
                            {"inlier_fraction", refinement.inlier_fraction},
                            {"landmark_fit",
                             {{"scale", refinement.landmark_fit.transform.scale}, {"rms", refinement.landmark_fit.rms}}}};
  if (refinement.proper_mean_distance) surface["proper_mean"] = *refinement.proper_mean_distance;
  if (refinement.mirror_mean_distance) surface["mirror_mean"] = *refinement.mirror_mean_distance;
  if (!refinement.stopped_coarse.empty()) surface["stopped_coarse"] = refinement.stopped_coarse;
  fit_json["surface"] = surface;
  if (!fit_json.contains("landmarks")) return;
  nlohmann::json& landmarks = fit_json["landmarks"];
  for (std::size_t i = 0; i < landmarks.size() && i < refinement.discrepancy.size(); ++i) {
    landmarks[i]["surface_discrepancy"] = finiteOrNull(refinement.discrepancy[i]);
    landmarks[i]["inconsistent"] = static_cast<bool>(refinement.inconsistent[i]);
  }
}

std::string formatSurfaceRefinement(const SurfaceRefinement& r) {
  std::string out = fmt::format(
      "surface  refined: symmetric distance mean {:.3f} mm (rms {:.3f}, p95 {:.3f}, max {:.3f}) after, {:.3f} mm "
      "(rms {:.3f}, p95 {:.3f}, max {:.3f}) from the landmarks alone\n",
      r.after.mean, r.after.rms, r.after.p95, r.after.max, r.before.mean, r.before.rms, r.before.p95, r.before.max);
  if (r.after.sampled()) {
    out += fmt::format("         exact distances from {} of the meshes' {} vertices, an even sample in space (meshes "
                       "over {} vertices)\n",
                       r.after.measured, r.after.vertices, kExactDistanceVertices);
  }
  out += fmt::format("         {} iterations, {}, {:.0f} % of the closest-point pairs kept\n", r.iterations,
                     r.converged ? "converged" : "not converged", 100.0 * r.inlier_fraction);
  if (r.proper_mean_distance && r.mirror_mean_distance) {
    out += fmt::format("         handedness by the surfaces: proper {:.3f} mm, mirror {:.3f} mm: {} kept\n",
                       *r.proper_mean_distance, *r.mirror_mean_distance, r.fit.mirrored ? "mirror" : "proper");
    if (!r.stopped_coarse.empty()) {
      out += fmt::format("         (the {} candidate was not refined past the coarse levels: its trimmed RMS there was "
                         "over 1.5 x the other's)\n",
                         r.stopped_coarse);
    }
  }
  for (std::size_t i = 0; i < r.discrepancy.size(); ++i) {
    out += fmt::format("         {:<24} {:8.3f} mm from the refined fit{}\n", r.fit.landmarkName(static_cast<Eigen::Index>(i)),
                       r.discrepancy[i], r.inconsistent[i] ? "  INCONSISTENT: re-pick it, or give it weight 0" : "");
  }
  return out;
}

}  // namespace osteoscale
