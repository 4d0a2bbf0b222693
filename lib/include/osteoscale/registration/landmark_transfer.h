#pragma once
/// @file landmark_transfer.h
/// An atlas's landmarks placed on a subject's bone from the two meshes alone, with no
/// anatomical frame and no landmark on the subject (docs/registration.md, "Landmark
/// transfer"): the global alignment of the atlas's mesh onto the subject's, the
/// surface-driven spline through its correspondences, each landmark mapped and moved onto
/// the subject's surface, with the map's error at it (docs/math.md). The one path of
/// `landmarks transfer` and Python's transfer_landmarks().

#include "osteoscale/core/warning.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh.h"
#include "osteoscale/models/models.h"
#include "osteoscale/registration/registration.h"
#include "osteoscale/scaling/scaling.h"

#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale {

struct LandmarkTransferRequest {
  const TriangleMesh* atlas_mesh = nullptr;
  const LandmarkSet* atlas_landmarks = nullptr;  ///< in the atlas mesh's frame, mm
  const TriangleMesh* subject_mesh = nullptr;
  ReflectionMode reflection = ReflectionMode::Forbid;
  /// similarity, or tps-surface (the default): the spline follows the subject's shape.
  ModelKind model = ModelKind::TpsSurface;
  SideLabels side_labels;  ///< swapped in the names on a mirror
  GlobalAlignmentOptions alignment;
};

/// A request from the front ends' words: @p reflection "forbid", "allow" or "force",
/// @p model "tps-surface" or "similarity", @p side_labels as SideLabels::parse() reads them
/// (empty: the default). The meshes and landmarks must outlive it.
/// @throws InvalidArgumentError for a word it does not know
LandmarkTransferRequest transferRequest(const TriangleMesh& atlas_mesh, const LandmarkSet& atlas_landmarks,
                                        const TriangleMesh& subject_mesh, std::string_view reflection,
                                        std::string_view model = "tps-surface", std::string_view side_labels = "");

struct TransferredLandmark {
  std::string name;        ///< relabelled on a mirror
  std::string atlas_name;
  Eigen::Vector3d atlas = Eigen::Vector3d::Zero();     ///< where the atlas has it, mm
  Eigen::Vector3d mapped = Eigen::Vector3d::Zero();    ///< the map of it
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< on the subject's surface: the closest point to `mapped`
  double surface_distance = 0.0;  ///< |mapped - position|, mm
  MapError error;                 ///< the map's error at it (map_error.h)
  bool on_surface = true;         ///< the atlas's landmark is meant to lie on the bone (not a centre)
};

struct LandmarkTransfer {
  GlobalAlignment alignment;
  ModelKind model = ModelKind::TpsSurface;
  bool mirrored = false;
  std::vector<TransferredLandmark> landmarks;  ///< of the atlas's landmarks with coordinates, in order
  /// When the subject's mesh holds several shells: the one transferred onto.
  std::shared_ptr<const TriangleMesh> shell;
  std::vector<Warning> warnings;
  std::vector<std::string> notes;  ///< what was done that a user should know (the shell)
  /// The transferred landmarks as a landmark set (their surface positions), each with its
  /// predicted_error, on_surface and method, so that the file reads back as landmarks.
  LandmarkSet landmarkSet(const std::string& origin) const;
};

/// @throws InvalidArgumentError for missing inputs, a model other than similarity or
///         tps-surface, and the errors of alignGlobally().
LandmarkTransfer transferLandmarks(const LandmarkTransferRequest& request);

/// A picked landmark against the transferred one of the same name.
struct PickAgainstTransfer {
  std::string name;
  double distance = 0.0;         ///< |picked - transferred|, mm
  double predicted_error = 0.0;  ///< the transferred landmark's, mm
  /// Beyond kPickFlagFactor x its predicted error and the same factor x the median
  /// disagreement: a landmark picked on the wrong feature.
  bool flagged = false;
};

/// How far beyond its bar, and beyond the set's median disagreement, a pick is flagged.
constexpr double kPickFlagFactor = 3.0;

/// Every landmark of @p picked that @p transfer placed too, by name, in @p transfer's order
/// (docs/registration.md, "Checking picks against a transfer"). The median is over all of
/// them, so that a rule whose picks all differ from the transfer by a few millimetres (an
/// extreme vertex against a correspondence) flags only the one far beyond the rest.
std::vector<PickAgainstTransfer> checkPicksAgainstTransfer(const LandmarkSet& picked, const LandmarkTransfer& transfer);

}  // namespace osteoscale
