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
  double rms_radius = 0.0;
};

PrincipalFrame principalFrame(const TriangleMesh& mesh) {
  PrincipalFrame frame;
  frame.centroid = mesh.vertices.rowwise().mean();
  const Eigen::Matrix3Xd centred = mesh.vertices.colwise() - frame.centroid;
  const Eigen::Matrix3d covariance = centred * centred.transpose() / static_cast<double>(mesh.vertexCount());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  frame.axes = solver.eigenvectors();
  frame.rms_radius = std::sqrt(covariance.trace());
  return frame;
}

void checkAlignmentInputs(const TriangleMesh& source, const TriangleMesh& target) {
  for (const TriangleMesh* mesh : {&source, &target}) {
    if (mesh->faceCount() < 4 || mesh->vertexCount() < 4) {
      throw InvalidArgumentError(fmt::format(
          "mesh '{}' has {} vertices and {} faces: a global alignment needs a bone's surface", mesh->origin,
          mesh->vertexCount(), mesh->faceCount()));
    }
  }
}

/// The start poses: the specimen's principal axes onto the subject's, with every sign of
/// the two shorter axes (the longest's sign fixed by the handedness) and turns about the
/// subject's long axis, for a bone whose cross-section is nearly round and whose shorter
/// axes the data do not fix. Each handedness the reflection mode allows.
std::vector<Candidate> startPoses(const PrincipalFrame& source, const PrincipalFrame& target, ReflectionMode reflection,
                                  const FitOptions& fit, int turns) {
  std::vector<Candidate> poses;
  const double scale = target.rms_radius / source.rms_radius;
  std::vector<Handedness> handednesses;
  if (reflection != ReflectionMode::Force) handednesses.push_back(Handedness::Proper);
  if (reflection != ReflectionMode::Forbid) handednesses.push_back(Handedness::Mirror);
  const Eigen::Vector3d long_axis = target.axes.col(2);
  for (Handedness handedness : handednesses) {
    const double wanted = handedness == Handedness::Mirror ? -1.0 : 1.0;
    for (int signs = 0; signs < 4; ++signs) {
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
        c.start.rotation = Eigen::AngleAxisd(2.0 * M_PI * turn / turns, long_axis).toRotationMatrix() * aligned;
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

/// The runner-up of @p poses, sorted best first: the best pose that is another answer
/// (another handedness, or turned by more than 20 degrees), not the same one found twice.
void recordRunnerUp(const std::vector<Candidate>& poses, GlobalAlignment& result) {
  result.runner_up_rms = std::numeric_limits<double>::infinity();
  for (std::size_t k = 1; k < poses.size(); ++k) {
    const bool other = poses[k].handedness != poses.front().handedness ||
                       angleBetween(poses[k].transform.rotation, poses.front().transform.rotation) > 20.0;
    if (other && std::isfinite(trimmedRmsOf(poses[k]))) {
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
  checkAlignmentInputs(source, target);
  std::optional<NearestSurface> target_built;
  std::thread second_core([&] { target_built.emplace(target); });
  const NearestSurface source_surface(source);
  second_core.join();
  const NearestSurface& target_surface = *target_built;
  const LandmarkPairs no_landmarks;
  const double round_off = 1e-12 * (target.vertices.rowwise().maxCoeff() - target.vertices.rowwise().minCoeff()).norm();
  const IcpProblem problem{no_landmarks, source, target, source_surface, target_surface, options.refinement, 0.0, round_off};
  FitOptions fit;
  fit.mirror_plane = MirrorPlane::X;
  std::vector<Candidate> poses = startPoses(principalFrame(source), principalFrame(target), reflection, fit, options.turns);
  for (Candidate& c : poses) registration_detail::refineCandidate(c, 0, kCoarseLevels, problem);
  std::sort(poses.begin(), poses.end(),
            [](const Candidate& a, const Candidate& b) { return trimmedRmsOf(a) < trimmedRmsOf(b); });
  GlobalAlignment result;
  result.candidates = static_cast<int>(poses.size());
  if (!std::isfinite(trimmedRmsOf(poses.front()))) {
    throw InvalidArgumentError(fmt::format("no start pose of '{}' on '{}' converged: {}", source.origin, target.origin,
                                           poses.front().diverged));
  }
  recordRunnerUp(poses, result);
  Candidate best = poses.front();
  result.coarse_rms = best.trimmed_rms;
  registration_detail::refineCandidate(best, kCoarseLevels, kLevels, problem);
  if (!best.diverged.empty()) throw InvalidArgumentError(best.diverged);
  result.transform = best.transform;
  result.handedness = best.handedness;
  result.iterations = best.iterations;
  result.after = registration_detail::mappedSurfaceDistance(source_surface, target_surface, best.transform);
  const Eigen::Vector3d extent = target.vertices.rowwise().maxCoeff() - target.vertices.rowwise().minCoeff();
  if (result.after.mean > 0.05 * extent.norm()) {
    throw InvalidArgumentError(fmt::format(
        "no pose of '{}' overlaps '{}': the best of {} leaves a mean distance of {:.1f} mm, {:.0f} % of the subject's "
        "{:.0f} mm extent; are they the same kind of bone, in one unit?",
        source.origin, target.origin, result.candidates, result.after.mean, 100.0 * result.after.mean / extent.norm(),
        extent.norm()));
  }
  result.decisive = !(result.decisiveness() < options.decisive_ratio);
  if (!result.decisive) {
    result.warnings.push_back(fmt::format(
        "the global alignment was not decisive: the runner-up pose ({}) fits the surfaces with a trimmed RMS of {:.2f} "
        "mm against the chosen one's {:.2f} mm (ratio {:.2f} < {:g}): the predicted errors include how far apart the two poses put each point; check the "
        "result, or give landmarks",
        handednessName(result.runner_up_handedness), result.runner_up_rms, result.coarse_rms, result.decisiveness(),
        options.decisive_ratio));
  }
  return result;
}

}  // namespace osteoscale
