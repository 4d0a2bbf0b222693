#pragma once
// The ICP of the surface refinement, shared by refineBySurface() and the global alignment
// (private to registration; docs/registration.md): one candidate pose and what each of its
// iterations reads.

#include "nearest_surface.h"

#include "osteoscale/registration/registration.h"

#include <string>
#include <vector>

namespace osteoscale::registration_detail {

/// One handedness of the refinement, and how its ICP went.
struct Candidate {
  Handedness handedness = Handedness::Proper;
  FitOptions options;            ///< the fit's options with this handedness fixed
  SimilarityTransform start;     ///< this handedness's own landmark fit
  SimilarityTransform transform;
  int iterations = 0;
  bool converged = false;
  double inlier_fraction = 0.0;
  double trimmed_rms = 0.0;  ///< at the last iteration
  bool stopped_coarse = false;  ///< settled by the coarse levels (see refineBySurface)
  std::string diverged;  ///< why the refinement ran away, when it did
};

/// What every ICP iteration of one refinement reads.
struct IcpProblem {
  const LandmarkPairs& pairs;
  const TriangleMesh& source;
  const TriangleMesh& target;
  const NearestSurface& source_surface;
  const NearestSurface& target_surface;
  const SurfaceRefinementOptions& refine;
  double landmark_weight_sum;  ///< sum of the landmarks' w^2
  double round_off;            ///< 1e-12 of the subject's extent: an exact copy's RMS jitter
  /// Each iteration's two directions of closest points on two cores; off where the
  /// candidates themselves are shared between the cores (refineOnTwoCores()).
  bool pairs_on_two_cores = true;
};

/// The coarse-to-fine levels (docs/registration.md): the first kCoarseLevels use 1/16 and
/// 1/4 of the samples.
constexpr int kLevels = 4;
constexpr int kCoarseLevels = 2;

/// ICP on @p c from its transform, through levels [@p first_level, @p end_level), with
/// its handedness fixed by c.options (Forbid: proper; Force: the mirror across
/// options.mirror_plane).
void refineCandidate(Candidate& c, int first_level, int end_level, const IcpProblem& p);

/// refineCandidate() on every pose of @p poses, the poses shared between two cores and
/// each pose's closest points then on its own core: many short ICPs keep both cores busy
/// without a thread an iteration. Each pose's result is what refineCandidate() gives it.
void refineOnTwoCores(std::vector<Candidate>& poses, int first_level, int end_level, const IcpProblem& p);

/// The exact symmetric distance between @p transform applied to the source surface and
/// the target surface (refineBySurface()'s measure).
SurfaceDistance mappedSurfaceDistance(const NearestSurface& source, const NearestSurface& target,
                                      const SimilarityTransform& transform,
                                      std::size_t vertex_limit = kExactDistanceVertices);

}  // namespace osteoscale::registration_detail
