// An atlas's landmarks onto a subject's bone from the meshes alone (landmark_transfer.h).

#include "osteoscale/registration/landmark_transfer.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace osteoscale {

namespace {

void checkTransferRequest(const LandmarkTransferRequest& request) {
  if (request.atlas_mesh == nullptr || request.subject_mesh == nullptr || request.atlas_landmarks == nullptr) {
    throw InvalidArgumentError("a landmark transfer needs the atlas's mesh and landmarks, and the subject's mesh");
  }
  if (request.model != ModelKind::Similarity && request.model != ModelKind::TpsSurface) {
    throw InvalidArgumentError(fmt::format("a landmark transfer maps by the similarity or by tps-surface, not {}",
                                           modelKindName(request.model)));
  }
}

/// The atlas landmarks that lie far from the atlas mesh are in another unit or frame.
void checkAtlasLandmarksOnMesh(const LandmarkTransferRequest& request, std::vector<Warning>& warnings) {
  std::vector<Eigen::Vector3d> positions;
  for (const Landmark& landmark : request.atlas_landmarks->landmarks) positions.push_back(landmark.position);
  const SurfaceIndex index(*request.atlas_mesh);
  const std::optional<Warning> units =
      farFromMeshWarning(*request.atlas_mesh, index, positions,
                         fmt::format("the atlas landmarks of '{}'", request.atlas_landmarks->origin),
                         request.atlas_landmarks->file_unit);
  if (units) warnings.push_back(*units);
}

/// From the pose, an affine ICP (closest points, then the least-squares affine map of
/// them, until it settles), so that the spline starts from where a stretch or a shear of
/// the bone puts the atlas and not only its similarity; then the spline through the
/// closest points under that map, refitted once under itself (docs/registration.md).
PointModel surfaceSpline(const TriangleMesh& atlas, const TriangleMesh& subject, const SimilarityTransform& pose,
                         ReflectionMode reflection) {
  const CorrespondenceSearch on_subject(subject);
  PointModel affine;
  PointMap map = pointMapOf(pose);
  double previous = std::numeric_limits<double>::infinity();
  for (int iteration = 0; iteration < 30; ++iteration) {
    const LandmarkPairs pairs = on_subject.pairs(map, atlas, 2000);
    const double rms = std::sqrt((map(pairs.source) - pairs.target).colwise().squaredNorm().mean());
    if (previous - rms <= 1e-3 * rms) break;  // settled
    previous = rms;
    affine = fitAffine(pairs, ReflectionMode::Allow);
    map = pointMapOf(affine);
  }
  PointModel spline;
  for (int round = 0; round < 2; ++round) {
    spline = fitThinPlateSplineChoosingLambda(on_subject.pairs(map, atlas, 200), reflection);
    map = pointMapOf(spline);
  }
  return spline;
}

/// The global alignment onto the subject's mesh, or, when it holds several shells (a tibia
/// with its fibula), onto each of the three largest, keeping the one the atlas fits best
/// for its size: the lowest mean distance over the shell's RMS radius.
/// @return the surface the transfer then uses
const TriangleMesh& alignToBestShell(const LandmarkTransferRequest& request, LandmarkTransfer& transfer) {
  std::vector<TriangleMesh> shells = significantShells(*request.subject_mesh);
  if (shells.size() < 2) {
    transfer.alignment = alignGlobally(*request.atlas_mesh, *request.subject_mesh, request.reflection, request.alignment);
    return *request.subject_mesh;
  }
  if (shells.size() > 3) shells.resize(3);
  double best = std::numeric_limits<double>::infinity();
  std::size_t kept = 0;
  for (std::size_t k = 0; k < shells.size(); ++k) {
    try {
      GlobalAlignment alignment = alignGlobally(*request.atlas_mesh, shells[k], request.reflection, request.alignment);
      const Eigen::Matrix3Xd centred = shells[k].vertices.colwise() - shells[k].vertices.rowwise().mean();
      const double radius = std::sqrt(centred.colwise().squaredNorm().mean());
      if (alignment.after.mean / radius < best) {
        best = alignment.after.mean / radius;
        kept = k;
        transfer.alignment = std::move(alignment);
      }
    } catch (const InvalidArgumentError&) {
      // a shell no pose overlaps is not the bone
    }
  }
  if (!std::isfinite(best)) {
    throw InvalidArgumentError(fmt::format("no pose of '{}' overlaps any of the {} shells of '{}'",
                                           request.atlas_mesh->origin, shells.size(), request.subject_mesh->origin));
  }
  transfer.shell = std::make_shared<const TriangleMesh>(std::move(shells[kept]));
  transfer.notes.push_back(fmt::format(
      "'{}' holds several shells; the landmarks were transferred onto {} ({} of its {} faces), which the atlas fits "
      "best for its size",
      request.subject_mesh->origin, transfer.shell->origin, transfer.shell->faceCount(), request.subject_mesh->faceCount()));
  return *transfer.shell;
}

}  // namespace

LandmarkTransferRequest transferRequest(const TriangleMesh& atlas_mesh, const LandmarkSet& atlas_landmarks,
                                        const TriangleMesh& subject_mesh, std::string_view reflection,
                                        std::string_view model, std::string_view side_labels) {
  LandmarkTransferRequest request;
  request.atlas_mesh = &atlas_mesh;
  request.atlas_landmarks = &atlas_landmarks;
  request.subject_mesh = &subject_mesh;
  request.reflection = parseReflectionMode(reflection);
  request.model = parseModelKind(model);
  if (!side_labels.empty()) request.side_labels = SideLabels::parse(side_labels);
  return request;
}

LandmarkSet LandmarkTransfer::landmarkSet(const std::string& origin) const {
  std::vector<std::string> names;
  Eigen::Matrix3Xd positions(3, static_cast<Eigen::Index>(landmarks.size()));
  for (std::size_t k = 0; k < landmarks.size(); ++k) {
    names.push_back(landmarks[k].name);
    positions.col(static_cast<Eigen::Index>(k)) = landmarks[k].position;
  }
  LandmarkSet set = landmarksFromArrays(names, positions, std::vector<double>(landmarks.size(), 1.0), origin);
  for (std::size_t k = 0; k < landmarks.size(); ++k) {
    const TransferredLandmark& t = landmarks[k];
    set.landmarks[k].extra = {{"predicted_error", fmt::format("{:.3f}", t.error.value)},
                              {"on_surface", t.on_surface ? "yes" : "no"},
                              {"method", fmt::format("transferred ({}{}) from {}", modelKindName(model),
                                                     mirrored ? ", mirrored" : "", t.atlas_name)}};
  }
  return set;
}

LandmarkTransfer transferLandmarks(const LandmarkTransferRequest& request) {
  checkTransferRequest(request);
  const TriangleMesh& atlas = *request.atlas_mesh;
  LandmarkTransfer transfer;
  checkAtlasLandmarksOnMesh(request, transfer.warnings);
  const TriangleMesh& subject = alignToBestShell(request, transfer);
  transfer.warnings.insert(transfer.warnings.end(), transfer.alignment.warnings.begin(), transfer.alignment.warnings.end());
  transfer.model = request.model;
  transfer.mirrored = transfer.alignment.handedness == Handedness::Mirror;
  const SimilarityTransform pose = transfer.alignment.transform;
  const PointMap similarity = pointMapOf(pose);
  PointModel spline;
  PointMap map = similarity;
  SurfaceErrorModel error;
  const SurfaceIndex subject_index(subject);
  if (request.model == ModelKind::TpsSurface) {
    spline = surfaceSpline(atlas, subject, pose, request.reflection);
    map = [&spline](const Eigen::Matrix3Xd& x) { return spline.apply(x); };
    error = surfaceErrorModel(similarity, atlas, subject, &map);
  } else {
    error = surfaceErrorModel(similarity, atlas, subject);
  }
  for (const Landmark& landmark : request.atlas_landmarks->landmarks) {
    if (!landmark.position.allFinite()) continue;
    TransferredLandmark t;
    t.atlas_name = landmark.name;
    t.name = transfer.mirrored ? request.side_labels.swap(landmark.name) : landmark.name;
    t.atlas = landmark.position;
    t.mapped = map(Eigen::Matrix3Xd(landmark.position)).col(0);
    // A landmark meant to lie on the bone goes onto the subject's surface; a centre (of the
    // femoral head) stays where the map puts it.
    const SurfacePoint closest = subject_index.closest(t.mapped);
    t.on_surface = expectedOnSurface(landmark);
    t.position = t.on_surface ? closest.position : t.mapped;
    t.surface_distance = closest.distance;
    t.error = error.errorAt(landmark.position);
    if (!transfer.alignment.decisive) {
      // Two poses the surfaces cannot tell apart (a nearly round shaft turned about its
      // axis): where they put the point apart is part of its error.
      const double ambiguity =
          (transfer.alignment.runner_up.apply(landmark.position) - pose.apply(landmark.position)).norm();
      t.error.value = std::hypot(t.error.value, ambiguity);
    }
    transfer.landmarks.push_back(t);
  }
  return transfer;
}

std::vector<PickAgainstTransfer> checkPicksAgainstTransfer(const LandmarkSet& picked, const LandmarkTransfer& transfer) {
  std::vector<PickAgainstTransfer> checks;
  std::vector<double> distances;
  for (const TransferredLandmark& t : transfer.landmarks) {
    const auto found = std::find_if(picked.landmarks.begin(), picked.landmarks.end(),
                                    [&](const Landmark& l) { return l.name == t.name && l.position.allFinite(); });
    if (found == picked.landmarks.end()) continue;
    PickAgainstTransfer check;
    check.name = t.name;
    check.distance = (found->position - t.position).norm();
    check.predicted_error = t.error.value;
    checks.push_back(check);
    distances.push_back(check.distance);
  }
  const double typical = median(distances);
  for (PickAgainstTransfer& check : checks) {
    check.flagged = check.distance > kPickFlagFactor * check.predicted_error && check.distance > kPickFlagFactor * typical;
  }
  return checks;
}

}  // namespace osteoscale
