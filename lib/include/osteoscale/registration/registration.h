#pragma once
/// @file registration.h
/// Surface refinement of a landmark fit: the specimen mesh brought onto the subject mesh
/// by a trimmed, symmetric iterative-closest-point similarity fit that keeps the
/// landmarks in its objective (docs/registration.md). The landmark fit gives the start
/// and the handedness; the refined fit says which landmarks disagree with the surfaces.

#include "osteoscale/core/warning.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/fit/map_error.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh.h"


#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace osteoscale {

namespace registration_detail {
class NearestSurface;  // nanoflann stays out of this header
}

/// A map of specimen points (columns, mm) to the subject's frame.
using PointMap = std::function<Eigen::Matrix3Xd(const Eigen::Matrix3Xd&)>;

/// @p map (a SimilarityTransform, a PointModel: anything with apply(Matrix3Xd)) as a
/// PointMap that holds its own copy.
template <typename Map>
PointMap pointMapOf(Map map) {
  return [map = std::move(map)](const Eigen::Matrix3Xd& x) { return map.apply(x); };
}

struct SurfaceRefinementOptions {
  /// The fraction of closest-point pairs kept each iteration, the nearest ones: a cut
  /// shaft or a partial scan has no partner, and trimming keeps it from pulling.
  double trim = 0.9;
  /// The landmarks' share of the objective: their weighted mean squared residual counts
  /// this many times the surface pairs' mean squared distance.
  double landmark_weight = 0.001;
  int max_iterations = 60;
  /// Stop when the trimmed RMS distance changes by less than this fraction.
  double tolerance = 1e-4;
  /// Vertices sampled from each mesh at the finest level; coarser levels take a quarter
  /// and a sixteenth (coarse to fine, every sample chosen by a fixed stride).
  std::size_t samples = 6000;
  /// A landmark is inconsistent when the refined fit puts it farther than this multiple
  /// of the median landmark discrepancy from where it was picked, and farther than
  /// inconsistent_min mm.
  double inconsistent_factor = 3.0;
  double inconsistent_min = 2.0;
};

/// Symmetric surface distance between two meshes in one frame, mm: from every vertex of
/// each to the other's surface, each distance exact (to the closest point of the other's
/// whole surface). mean and rms are the means of the two directions'; p95 and max are
/// over both directions' distances together. A mesh of more than kExactDistanceVertices
/// vertices is measured at every k-th of its vertices in Z-order (an even spread over its
/// surface), and the output says so (docs/registration.md, "What it reports").
struct SurfaceDistance {
  double mean = 0.0;
  double rms = 0.0;
  double p95 = 0.0;
  double max = 0.0;
  std::size_t vertices = 0;  ///< of both meshes
  std::size_t measured = 0;  ///< of them; fewer than vertices when sampled
  bool sampled() const { return measured < vertices; }
};

/// The most vertices of one mesh whose distances are all measured; a CT segmentation has
/// over a million, where a sample of this many gives the mean to within 0.01 mm.
constexpr std::size_t kExactDistanceVertices = 100000;

/// @param vertex_limit  the most vertices of one mesh measured (every k-th beyond it).
SurfaceDistance symmetricSurfaceDistance(const TriangleMesh& a, const TriangleMesh& b,
                                         std::size_t vertex_limit = kExactDistanceVertices);

/// The two handednesses a refinement may try in ReflectionMode::Allow.
enum class Handedness { Proper, Mirror };

/// "proper" or "mirror", as the outputs name them.
constexpr std::string_view handednessName(Handedness handedness) {
  return handedness == Handedness::Mirror ? "mirror" : "proper";
}

/// In Allow mode both handednesses go through the coarse levels; one whose trimmed RMS
/// there is over this many times the other's is not refined further: the finer levels
/// only polish, and would not close such a gap (docs/registration.md).
constexpr double kDecisiveRatio = 1.5;

struct SurfaceRefinement {
  FitResult fit;               ///< the refined fit; its residuals are the landmarks' after refinement
  FitResult landmark_fit;      ///< the start
  SurfaceDistance before, after;
  int iterations = 0;
  bool converged = false;
  double inlier_fraction = 0.0;  ///< of the pairs within the trimmed set's distance bound, at the end
  /// In ReflectionMode::Allow: both handedness candidates refined; the symmetric mean
  /// distance of each, and which was kept (the smaller).
  std::optional<double> proper_mean_distance;
  std::optional<double> mirror_mean_distance;
  /// The candidate that was decisively worse after the coarse levels (kDecisiveRatio) and
  /// not refined further (its mean distance is then at that point), if one was.
  std::optional<Handedness> stopped_coarse;
  /// Per landmark of fit: |T(x_i) - y_i| after refinement, mm (NaN for weight 0).
  std::vector<double> discrepancy;
  std::vector<bool> inconsistent;
  std::vector<Warning> warnings;
};

/// Refines the landmark fit of @p pairs by the surfaces of @p source (specimen frame) and
/// @p target (subject frame). The result never has a larger symmetric mean distance than
/// the landmark fit: when refinement does not lower it, the landmark fit is kept, with a
/// warning.
/// @throws InvalidArgumentError for a mesh without faces, meshes that do not overlap after
///         the landmark fit, or a refinement whose scale runs away (more than 2x from the
///         landmark fit's); the errors of fitSimilarity().
SurfaceRefinement refineBySurface(const LandmarkPairs& pairs, const TriangleMesh& source, const TriangleMesh& target,
                                  const FitOptions& fit_options, const SurfaceRefinementOptions& options = {});

struct GlobalAlignmentOptions {
  int turns = 6;  ///< start poses about the subject's long axis, per sign choice
  /// The distinct answers of the first, coarsest level refined further (the rest are the
  /// same poses found again, or worse ones).
  int answers = 6;
  /// The most ICP iterations a start pose gets at the first level.
  int search_iterations = 20;
  /// Warn when the runner-up pose fits within this ratio of the chosen one's trimmed RMS.
  double decisive_ratio = 1.5;
  /// Refuse when the two bones' slenderness (their shorter principal radii over their
  /// longest) differs by more than this factor: a fibula is not a tibia.
  double shape_factor = 1.5;
  /// Warn that a pose that is not decisive and leaves a mean distance over this fraction
  /// of the subject's extent may be a bone of another kind: a tibia laid along a femur
  /// (docs/registration.md).
  double loose_overlap = 0.01;
  SurfaceRefinementOptions refinement;  ///< the ICP's (its landmark weight is unused)
};

/// Where the specimen's surface lies on the subject's, found without landmarks.
struct GlobalAlignment {
  SimilarityTransform transform;  ///< specimen -> subject
  Handedness handedness = Handedness::Proper;
  int candidates = 0;    ///< start poses tried
  int iterations = 0;    ///< of the chosen pose's full refinement
  double coarse_rms = 0.0;  ///< the chosen pose's trimmed RMS after the coarse levels, mm
  /// The best pose that is another answer (the other handedness, or turned by over 20
  /// degrees), at the same levels; infinite when there is none.
  double runner_up_rms = 0.0;
  Handedness runner_up_handedness = Handedness::Proper;
  SimilarityTransform runner_up;  ///< its pose (after the coarse levels)
  SurfaceDistance after;  ///< the symmetric distance under the chosen transform
  std::vector<Warning> warnings;
  /// runner-up / chosen: how decisive the choice was (above 1; the higher the better).
  double decisiveness() const { return runner_up_rms / coarse_rms; }
  /// Below GlobalAlignmentOptions::decisive_ratio: the surfaces cannot tell the two poses apart.
  bool decisive = true;
};

/// The pose of @p source on @p target with no landmarks (docs/registration.md, "Global
/// alignment"): the principal axes matched with every sign and 6 turns about the long
/// axis (and the mirrors where @p reflection allows), each refined by the first level of
/// the refinement's ICP, the best distinct answers by the second, the best by trimmed RMS
/// then refined in full. Any rotation, any
/// translation, and a scale the RMS radii give.
/// @throws InvalidArgumentError for a mesh of fewer than 4 faces; for bones of other
///         shapes (GlobalAlignmentOptions::shape_factor); and when no pose overlaps (a
///         mean distance over 5 % of the subject's extent).
GlobalAlignment alignGlobally(const TriangleMesh& source, const TriangleMesh& target, ReflectionMode reflection,
                              const GlobalAlignmentOptions& options = {});

/// surfaceCorrespondences() under any map of the specimen onto the subject.
LandmarkPairs surfaceCorrespondences(const PointMap& map, const TriangleMesh& source, const TriangleMesh& target,
                                     std::size_t count = 200);

/// The subject's surface indexed once for many surfaceCorrespondences() under a map that
/// changes (an ICP of affine maps): each call then costs its queries, not a new index.
class CorrespondenceSearch {
 public:
  /// @p target must outlive the search.
  explicit CorrespondenceSearch(const TriangleMesh& target);
  ~CorrespondenceSearch();
  CorrespondenceSearch(const CorrespondenceSearch&) = delete;
  CorrespondenceSearch& operator=(const CorrespondenceSearch&) = delete;
  /// surfaceCorrespondences(map, source, target, count) on the indexed target.
  LandmarkPairs pairs(const PointMap& map, const TriangleMesh& source, std::size_t count = 200) const;

 private:
  std::unique_ptr<const registration_detail::NearestSurface> target_;
};

/// One shell of a subject mesh that holds several (meshShells(): a tibia with its fibula).
struct ShellChoice {
  std::size_t index = 0;  ///< in meshShells() order, the largest first
  std::size_t count = 0;  ///< shells of 1 % of the faces or more
  TriangleMesh mesh;
  double mean_distance = 0.0;  ///< of the mapped specimen samples from it, mm
  std::string description;     ///< a sentence for the outputs
};

/// The shell of @p target that @p source lies on under @p map: the nearest, by the mean
/// distance of 500 mapped specimen vertices (docs/registration.md, "Meshes of several
/// shells"). std::nullopt when @p target has one shell of 1 % of its faces or more.
std::optional<ShellChoice> nearestShell(const TriangleMesh& source, const TriangleMesh& target, const PointMap& map);

/// Dense correspondences for a surface-driven thin-plate spline (models.h, tps-surface):
/// about @p count specimen vertices, taken by a fixed stride, each paired with its exact
/// closest point on the subject surface under the refined fit. The farthest 10 % are
/// left out, as the refinement trims them: a cut shaft or a scan's hole has no partner.
/// The pairs' names are "surface<k>"; all weigh 1.
LandmarkPairs surfaceCorrespondences(const SurfaceRefinement& refinement, const TriangleMesh& source,
                                     const TriangleMesh& target, std::size_t count = 200);

struct SurfaceErrorOptions {
  std::size_t samples = 1500;  ///< specimen vertices taken, by a fixed stride
  double kernel = 5.0;         ///< mm: the neighbourhood of the local disagreement, at least
  int patches = 12;            ///< the jackknife's surface patches
};

/// The error model of @p map at points of the specimen's bone (map_error.h; docs/math.md,
/// "The error of the map at a mapped point"), from where @p source's vertices land on
/// @p target. With @p surface_spline, @p map is the refined similarity a tps-surface
/// spline started from, and the model is the spline's.
/// @throws InvalidArgumentError for a mesh without faces.
SurfaceErrorModel surfaceErrorModel(const PointMap& map, const TriangleMesh& source, const TriangleMesh& target,
                                    const PointMap* surface_spline = nullptr, const SurfaceErrorOptions& options = {});

}  // namespace osteoscale
