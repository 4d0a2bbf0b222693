#pragma once
/// @file fit_workflow.h
/// `osteoscale fit` as one call, for the command line and the Python module alike: the
/// similarity fit (or its surface refinement), the FLE of the predicted error by
/// leave-one-out, the model choice, and the fit JSON and text they print.

#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh.h"
#include "osteoscale/models/models.h"
#include "osteoscale/registration/registration.h"
#include "osteoscale/report/report.h"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

struct FitRequest {
  FitOptions fit;
  /// similarity (the default), affine, tps, tps-surface; std::nullopt: auto (docs/models.md).
  std::optional<ModelKind> model = ModelKind::Similarity;
  /// The user's RMS picking error, mm; else leave-one-out measures the FLE.
  std::optional<double> fle;
  /// Both set: the fit is refined by the surfaces (docs/registration.md).
  const TriangleMesh* source_mesh = nullptr;
  const TriangleMesh* target_mesh = nullptr;
  SurfaceRefinementOptions refinement;
  FitProvenance provenance;
};

struct FitOutcome {
  FitResult fit;  ///< the similarity: the landmark fit, or its surface refinement
  std::optional<SurfaceRefinement> refinement;
  std::optional<ModelSelection> models;  ///< when another model than the similarity, or auto, was asked for
  nlohmann::json json;                   ///< what `fit --json` writes, but for the landmarks (formatFitOutcomeJson)
  std::string text;                      ///< what `fit` prints
  std::vector<std::string> warnings;     ///< the refinement's (the fit's own are in fit.warnings and the text)
};

/// @throws InvalidArgumentError for a request that does not hold together (one mesh of
///         two, tps-surface without meshes), and the errors of each stage.
FitOutcome fitLandmarkPairs(const LandmarkPairs& pairs, const FitRequest& request);

/// What `fit --json` writes: the outcome's json with the fit's landmarks, formatted.
std::string formatFitOutcomeJson(const FitOutcome& outcome);

/// Every warning of the outcome: the fit's own (which its text also gives), then the
/// refinement's.
std::vector<std::string> fitOutcomeWarnings(const FitOutcome& outcome);

}  // namespace osteoscale
