#pragma once
/// @file fit_bone.h
/// One bone's fit, the one path that `fit`, Python's fit() and each bone of `run` take:
/// the similarity fit or its surface refinement, leave-one-out with the FLE of the
/// predicted error, the model choice, and the fit's JSON and text. The front ends only
/// parse their arguments into a BoneFitRequest; every check of the request is here.

#include "osteoscale/core/warning.h"
#include "osteoscale/crossval/crossval.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh.h"
#include "osteoscale/models/models.h"
#include "osteoscale/registration/registration.h"
#include "osteoscale/report/report.h"
#include "osteoscale/scaling/scaling.h"

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

struct BoneFitRequest {
  FitOptions fit;
  /// similarity (the default), affine, tps, tps-surface; std::nullopt: auto (docs/models.md).
  std::optional<ModelKind> model = ModelKind::Similarity;
  /// The user's RMS picking error, mm; else leave-one-out measures the FLE.
  std::optional<double> fle;
  /// Refine the fit by the surfaces of both meshes (docs/registration.md). Without it, the
  /// meshes, when both are given, measure the map's error (docs/math.md).
  bool refine_surface = false;
  const TriangleMesh* source_mesh = nullptr;  ///< the specimen's bone, in the source landmarks' frame
  const TriangleMesh* target_mesh = nullptr;  ///< the subject's
  SurfaceRefinementOptions refinement;
  /// Leave-one-out's flag of a misplaced landmark (CrossValidationOptions).
  double flag_factor = CrossValidationOptions{}.flag_factor;
  double flag_min_distance = CrossValidationOptions{}.flag_min_distance;
  FitProvenance provenance;
};

struct BoneFit {
  FitResult fit;  ///< the similarity: the landmark fit, or its surface refinement
  std::optional<SurfaceRefinement> refinement;
  /// Leave-one-out of the chosen model; none with fewer than 4 landmarks (crossval_note).
  std::optional<CrossValidationResult> crossval;
  std::string crossval_note;
  std::optional<double> given_fle;  ///< the request's FLE, which stands in when there is no leave-one-out
  std::optional<ModelSelection> models;  ///< when another model than the similarity, or auto, was asked for
  std::vector<Warning> refinement_warnings;
  std::vector<Warning> model_warnings;  ///< a chosen model whose handedness is not the similarity's
  /// When the subject's mesh holds several shells (a tibia with its fibula): the one the
  /// specimen lies on after the landmark fit, which the refinement and the error model use.
  std::shared_ptr<const TriangleMesh> target_shell;
  std::string target_shell_note;  ///< which shell, and why
  /// The chosen map's error from the two surfaces (map_error.h), when both meshes are given.
  SurfaceErrorModel surface_error;
  /// With surface refinement: the same for the landmark fit it started from, to show what
  /// the refinement bought.
  SurfaceErrorModel landmark_fit_surface_error;
};

/// @throws InvalidArgumentError for a request that does not hold together: one mesh
///         only, refinement without both meshes, tps-surface without refinement.
void checkBoneFitRequest(const BoneFitRequest& request);

/// The first stage of fitBone(): the similarity fit of @p pairs, or its surface refinement.
BoneFit fitBoneSimilarity(const LandmarkPairs& pairs, const BoneFitRequest& request);

/// The second stage: leave-one-out with the FLE of the predicted error (docs/math.md,
/// "Predicted error"), the model choice (docs/models.md), and with both meshes the chosen
/// map's surface error model.
void crossValidateBone(BoneFit& bone, const LandmarkPairs& pairs, const BoneFitRequest& request);

/// checkBoneFitRequest(), then both stages.
BoneFit fitBone(const LandmarkPairs& pairs, const BoneFitRequest& request);

/// The subject's surface the fit uses: its chosen shell, or the request's whole mesh.
const TriangleMesh& subjectSurface(const BoneFit& bone, const BoneFitRequest& request);

/// How the bone's points are mapped, by the chosen model, with the FLE leave-one-out measured.
BoneMapping boneMapping(const BoneFit& bone);


/// What `fit --json` writes, and `run` as fits/<bone>.json: the fit, the refinement, the
/// prediction FLE, the models, how far the chosen model brings the specimen's surface
/// (`surface.model_after`), and the landmarks, formatted one at a time.
std::string formatBoneFitJson(const BoneFit& bone, const BoneFitRequest& request);

/// The text `fit` prints, and `run` writes as fits/<bone>.txt, after @p summary
/// (formatFitSummary() of the fit).
std::string boneFitText(const BoneFit& bone, const std::string& summary);

/// fitBone() with its outputs formatted: what `fit` writes (`json`, with @p with_json)
/// and prints (`text`), and Python's fit() returns.
struct FormattedBoneFit {
  BoneFit bone;
  std::string json;
  std::string text;
};
FormattedBoneFit fitAndFormatBone(const LandmarkPairs& pairs, const BoneFitRequest& request, bool with_json = true);

/// Every warning of the fit: the fit's own (which its text also gives), the refinement's,
/// the model's and its leave-one-out's (a flagged landmark), as its JSON gives them.
std::vector<Warning> boneFitWarnings(const BoneFit& bone);

}  // namespace osteoscale
