// Global alignment of two bone surfaces without landmarks (registration.h, alignGlobally();
// docs/registration.md, "Global alignment"): candidate poses from the principal axes, each
// refined coarsely by the refinement's own ICP, the best finished in full.

#include "osteoscale/registration/registration.h"

#include "icp.h"

#include "osteoscale/core/error.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

namespace osteoscale {

namespace {

using registration_detail::Candidate;
using registration_detail::IcpProblem;
using registration_detail::kCoarseLevels;
using registration_detail::kLevels;
using registration_detail::NearestSurface;

/// A mesh's centroid and principal axes (columns, the longest last), over its vertices.
struct PrincipalFrame {
  Eigen::Vector3d centroid;
  Eigen::Matrix3d axes;
  Eigen::Vector3d radii;  ///< along the axes, shortest first
  double rms_radius = 0.0;
};

PrincipalFrame principalFrame(const TriangleMesh& mesh) {
  PrincipalFrame frame;
  frame.centroid = mesh.vertices.rowwise().mean();
  const Eigen::Matrix3Xd centred = mesh.vertices.colwise() - frame.centroid;
  const Eigen::Matrix3d covariance = centred * centred.transpose() / static_cast<double>(mesh.vertexCount());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  frame.axes = solver.eigenvectors();
  frame.radii = solver.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  frame.rms_radius = std::sqrt(covariance.trace());
  return frame;
}

/// The principal radii of a mesh's surface, shortest first: the square roots of the
/// eigenvalues of its area-weighted second moments, which a mesh's density does not move
/// (a display mesh's few large faces count as much as a CT mesh's many small ones).
Eigen::Vector3d surfaceRadii(const TriangleMesh& mesh) {
  double area = 0.0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f)), b = mesh.vertices.col(mesh.faces(1, f)),
                          c = mesh.vertices.col(mesh.faces(2, f));
    const double face_area = 0.5 * (b - a).cross(c - a).norm();
    const Eigen::Vector3d centre = (a + b + c) / 3.0;
    area += face_area;
    first += face_area * centre;
    second += face_area * centre * centre.transpose();
  }
  if (!(area > 0.0)) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d mean = first / area;
  const Eigen::Matrix3d covariance = second / area - mean * mean.transpose();
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvalues().cwiseMax(0.0).cwiseSqrt();
}

void checkAlignmentInputs(const TriangleMesh& source, const TriangleMesh& target, double shape_factor) {
  for (const TriangleMesh* mesh : {&source, &target}) {
    if (mesh->faceCount() < 4 || mesh->vertexCount() < 4) {
      throw InvalidArgumentError(fmt::format(
          "mesh '{}' has {} vertices and {} faces: a global alignment needs a bone's surface", mesh->origin,
          mesh->vertexCount(), mesh->faceCount()));
    }
  }
  // A similarity keeps a bone's slenderness, and bones of one kind share it closely
  // (tibiae 0.11 and 0.14, fibulae 0.05, patellae 0.56 and 0.99: docs/registration.md).
  const Eigen::Vector3d s = surfaceRadii(source), t = surfaceRadii(target);
  if (!(s(2) > 0.0 && t(2) > 0.0)) return;
  for (int axis = 0; axis < 2; ++axis) {
    const double ratio = (t(axis) / t(2)) / (s(axis) / s(2));
    if (!(ratio <= shape_factor && ratio >= 1.0 / shape_factor)) {
      throw InvalidArgumentError(fmt::format(
          "'{}' is not shaped like '{}': their principal radii are {:.1f}, {:.1f}, {:.1f} mm against {:.1f}, {:.1f}, "
          "{:.1f} mm, so the {} radius over the longest is {:.3f} against {:.3f}, {:.2f} times apart (at most {:g}); "
          "is the subject the same bone as the atlas, and whole?",
          target.origin, source.origin, t(0), t(1), t(2), s(0), s(1), s(2), axis == 0 ? "shortest" : "middle",
          t(axis) / t(2), s(axis) / s(2), std::max(ratio, 1.0 / ratio), shape_factor));
    }
  }
}

/// A bone whose middle principal radius is over this fraction of its longest is a disc.
constexpr double kDiscRatio = 0.85;

/// The start poses: the specimen's principal axes onto the subject's, with every sign of
/// the two shorter axes (the longest's sign fixed by the handedness) and turns about the
/// subject's long axis, for a bone whose cross-section is nearly round and whose shorter
/// axes the data do not fix (about the short axis for a disc). Each handedness the
/// reflection mode allows.
/// A half turn about the long axis flips both shorter axes, so with an even number of
/// turns those of one sign pair already hold its opposite's: only the first shorter
/// axis's two signs are then taken. About the short axis, a half turn flips the two
/// longer axes, and the same two sign pairs hold the other two.
std::vector<Candidate> startPoses(const PrincipalFrame& source, const PrincipalFrame& target, ReflectionMode reflection,
                                  const FitOptions& fit, int turns) {
  std::vector<Candidate> poses;
  const double scale = target.rms_radius / source.rms_radius;
  std::vector<Handedness> handednesses;
  if (reflection != ReflectionMode::Force) handednesses.push_back(Handedness::Proper);
  if (reflection != ReflectionMode::Forbid) handednesses.push_back(Handedness::Mirror);
  // The axis the data do not orient the bone about: the long axis of a rod (a shaft's
  // two shorter radii nearly equal), but the short axis of a disc (a patella's two longer
  // radii nearly equal, 11.7 and 11.7 mm), about which its in-plane axes are arbitrary.
  const Eigen::Vector3d& r = target.radii;
  const bool disc = r(1) > kDiscRatio * r(2) && r(1) * r(1) > r(0) * r(2);
  const Eigen::Vector3d turn_axis = target.axes.col(disc ? 0 : 2);
  for (Handedness handedness : handednesses) {
    const double wanted = handedness == Handedness::Mirror ? -1.0 : 1.0;
    const int sign_pairs = turns % 2 == 0 ? 2 : 4;
    for (int signs = 0; signs < sign_pairs; ++signs) {
      Eigen::Vector3d d(signs & 1 ? -1.0 : 1.0, signs & 2 ? -1.0 : 1.0, 1.0);
      const Eigen::Matrix3d base = target.axes * d.asDiagonal() * source.axes.transpose();
      if (base.determinant() * wanted < 0.0) d(2) = -1.0;
      const Eigen::Matrix3d aligned = target.axes * d.asDiagonal() * source.axes.transpose();
      for (int turn = 0; turn < turns; ++turn) {
        Candidate c;
        c.handedness = handedness;
        c.options = fit;
        c.options.reflection = handedness == Handedness::Mirror ? ReflectionMode::Force : ReflectionMode::Forbid;
        c.start.scale = scale;
        c.start.rotation = Eigen::AngleAxisd(2.0 * M_PI * turn / turns, turn_axis).toRotationMatrix() * aligned;
        c.start.translation = target.centroid - scale * c.start.rotation * source.centroid;
        c.transform = c.start;
        poses.push_back(c);
      }
    }
  }
  return poses;
}

/// The angle between two rotations, in degrees.
double angleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double c = std::clamp(((a.transpose() * b).trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

double trimmedRmsOf(const Candidate& c) {
  return c.diverged.empty() ? c.trimmed_rms : std::numeric_limits<double>::infinity();
}

/// Whether two poses are two answers, not the same one found twice: another handedness,
/// or turned by more than 20 degrees.
bool otherAnswer(const Candidate& a, const Candidate& b) {
  return a.handedness != b.handedness || angleBetween(a.transform.rotation, b.transform.rotation) > 20.0;
}

void sortBestFirst(std::vector<Candidate>& poses) {
  std::sort(poses.begin(), poses.end(),
            [](const Candidate& a, const Candidate& b) { return trimmedRmsOf(a) < trimmedRmsOf(b); });
}

/// The best @p count distinct answers of @p poses, sorted best first: the many starts that
/// settled on one pose at the first level go on as one, so the second level refines each
/// answer once and the runner-up is still the best other answer.
std::vector<Candidate> distinctAnswers(const std::vector<Candidate>& poses, std::size_t count) {
  std::vector<Candidate> kept;
  for (const Candidate& c : poses) {
    if (kept.size() == count || !std::isfinite(trimmedRmsOf(c))) break;
    if (std::all_of(kept.begin(), kept.end(), [&](const Candidate& k) { return otherAnswer(c, k); })) kept.push_back(c);
  }
  return kept;
}

/// Sorts @p poses best first and keeps their best @p answers distinct answers.
/// @throws InvalidArgumentError when no pose converged
void keepBestAnswers(std::vector<Candidate>& poses, int answers, const TriangleMesh& source, const TriangleMesh& target) {
  sortBestFirst(poses);
  if (!std::isfinite(trimmedRmsOf(poses.front()))) {
    throw InvalidArgumentError(fmt::format("no start pose of '{}' on '{}' converged: {}", source.origin, target.origin,
                                           poses.front().diverged));
  }
  poses = distinctAnswers(poses, static_cast<std::size_t>(answers));
}

/// Refuses a pose that overlaps nothing, and warns of one that the surfaces cannot tell
/// from another, saying also when it overlaps as loosely as a bone of another kind.
void judgeOverlap(GlobalAlignment& result, const GlobalAlignmentOptions& options, const TriangleMesh& source,
                  const TriangleMesh& target) {
  const double extent = target.extent().norm();
  if (result.after.mean > 0.05 * extent) {
    throw InvalidArgumentError(fmt::format(
        "no pose of '{}' overlaps '{}': the best of {} leaves a mean distance of {:.1f} mm, {:.0f} % of the subject's "
        "{:.0f} mm extent; are they the same kind of bone, in one unit?",
        source.origin, target.origin, result.candidates, result.after.mean, 100.0 * result.after.mean / extent, extent));
  }
  result.decisive = !(result.decisiveness() < options.decisive_ratio);
  if (result.decisive) return;
  result.warnings.emplace_back(WarningCode::AlignmentNotDecisive, fmt::format(
      "the global alignment was not decisive: the runner-up pose ({}) fits the surfaces with a trimmed RMS of {:.2f} "
      "mm against the chosen one's {:.2f} mm (ratio {:.2f} < {:g}): the predicted errors include how far apart the "
      "two poses put each point; check the result, or give landmarks",
      handednessName(result.runner_up_handedness), result.runner_up_rms, result.coarse_rms, result.decisiveness(),
      options.decisive_ratio));
  if (result.after.mean > options.loose_overlap * extent) {
    // Bones of one kind that the surfaces cannot orient still overlap closely (a round
    // shaft turned about its axis); two kinds of long bone overlap loosely in many poses.
    result.warnings.emplace_back(WarningCode::AlignmentLooseOverlap, fmt::format(
        "the chosen pose also overlaps loosely: a mean distance of {:.1f} mm, {:.1f} % of the subject's {:.0f} mm "
        "extent, as a bone of another kind leaves (the VHF tibia laid on her femur: 1.3 %) and as a coarse display "
        "mesh may; check that '{}' and '{}' are the same bone",
        result.after.mean, 100.0 * result.after.mean / extent, extent, source.origin, target.origin));
  }
}

/// The runner-up of @p poses, sorted best first: the best pose that is another answer.
void recordRunnerUp(const std::vector<Candidate>& poses, GlobalAlignment& result) {
  result.runner_up_rms = std::numeric_limits<double>::infinity();
  for (std::size_t k = 1; k < poses.size(); ++k) {
    if (otherAnswer(poses[k], poses.front()) && std::isfinite(trimmedRmsOf(poses[k]))) {
      result.runner_up_rms = trimmedRmsOf(poses[k]);
      result.runner_up_handedness = poses[k].handedness;
      result.runner_up = poses[k].transform;
      return;
    }
  }
}

}  // namespace

GlobalAlignment alignGlobally(const TriangleMesh& source, const TriangleMesh& target, ReflectionMode reflection,
                              const GlobalAlignmentOptions& options) {
  checkAlignmentInputs(source, target, options.shape_factor);
  std::optional<NearestSurface> target_built;
  std::thread second_core([&] { target_built.emplace(target); });
  const NearestSurface source_surface(source);
  second_core.join();
  const NearestSurface& target_surface = *target_built;
  const LandmarkPairs no_landmarks;
  const double round_off = 1e-12 * target.extent().norm();
  const auto icpWith = [&](const SurfaceRefinementOptions& refine) {  // @p refine outlives the problem
    return IcpProblem{no_landmarks, source, target, source_surface, target_surface, refine, 0.0, round_off};
  };
  const IcpProblem problem = icpWith(options.refinement);
  // The search ranks every start by where a short ICP takes it: a start near an answer
  // settles in 5-17 iterations (the VHF tibiae), one that is still moving after
  // search_iterations is far from any, and its rank is all that is needed of it.
  SurfaceRefinementOptions search_options = options.refinement;
  search_options.max_iterations = std::min(search_options.max_iterations, options.search_iterations);
  const IcpProblem search = icpWith(search_options);
  FitOptions fit;
  fit.mirror_plane = MirrorPlane::X;
  std::vector<Candidate> poses = startPoses(principalFrame(source), principalFrame(target), reflection, fit, options.turns);
  GlobalAlignment result;
  result.candidates = static_cast<int>(poses.size());
  registration_detail::refineOnTwoCores(poses, 0, 1, search);
  keepBestAnswers(poses, options.answers, source, target);
  registration_detail::refineOnTwoCores(poses, 1, kCoarseLevels, problem);
  keepBestAnswers(poses, options.answers, source, target);
  recordRunnerUp(poses, result);
  Candidate best = poses.front();
  result.coarse_rms = best.trimmed_rms;
  registration_detail::refineCandidate(best, kCoarseLevels, kLevels, problem);
  if (!best.diverged.empty()) throw InvalidArgumentError(best.diverged);
  result.transform = best.transform;
  result.handedness = best.handedness;
  result.iterations = best.iterations;
  result.after = registration_detail::mappedSurfaceDistance(source_surface, target_surface, best.transform);
  judgeOverlap(result, options, source, target);
  return result;
}

}  // namespace osteoscale
