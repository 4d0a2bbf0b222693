// `osteoscale fit` as one call (fit_workflow.h): the command line and the Python module
// both parse their arguments and call this.

#include "osteoscale/pipeline/fit_workflow.h"

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/report/crossval_report.h"
#include "osteoscale/core/error.h"
#include "osteoscale/report/model_report.h"
#include "osteoscale/report/surface_report.h"

#include <future>

namespace osteoscale {

FitOutcome fitLandmarkPairs(const LandmarkPairs& pairs, const FitRequest& request) {
  if ((request.source_mesh == nullptr) != (request.target_mesh == nullptr)) {
    throw InvalidArgumentError("surface refinement needs both meshes: the specimen's and the subject's");
  }
  const bool refine = request.source_mesh != nullptr;
  if (request.model == ModelKind::TpsSurface && !refine) {
    throw InvalidArgumentError(
        "--model tps-surface is driven by the surface refinement: give --refine surface and both meshes");
  }
  FitOutcome out;
  if (refine) {
    out.refinement = refineBySurface(pairs, *request.source_mesh, *request.target_mesh, request.fit, request.refinement);
    out.fit = out.refinement->fit;
    out.warnings.insert(out.warnings.end(), out.refinement->warnings.begin(), out.refinement->warnings.end());
  } else {
    out.fit = fitSimilarity(pairs, request.fit);
  }
  // The summary's table, a row a landmark, on a second thread while leave-one-out runs:
  // for 10^6 landmarks the two are of a size (docs/performance.md).
  std::future<std::string> summary =
      std::async(std::launch::async, [&] { return formatFitSummary(out.fit, request.provenance); });
  // The landmarks are left to formatFitOutcomeJson(), which writes them one at a time.
  out.json = fitToJsonWithoutLandmarks(out.fit, request.provenance);
  if (out.refinement) addSurfaceRefinement(out.json, *out.refinement);
  // The FLE of the predicted error: the user's, or leave-one-out's when the landmarks
  // allow one (docs/math.md, "Predicted error").
  CrossValidationOptions cv;
  cv.fit = request.fit;
  cv.fle = request.fle;
  if (request.fle) {
    addPredictionFle(out.json, *request.fle, "given");
  } else {
    try {
      const CrossValidationResult result = leaveOneOut(pairs, cv);
      addPredictionFle(out.json, result.fle, result.fle_source);
    } catch (const Error&) {
      // Fewer than 4 landmarks, or a degenerate fold: no measured FLE; scale says so.
    }
  }
  if (request.model != ModelKind::Similarity) {
    ModelSelectionOptions select;
    select.model = request.model;
    select.crossval = cv;
    std::optional<LandmarkPairs> surface;
    if (out.refinement) surface = surfaceCorrespondences(*out.refinement, *request.source_mesh, *request.target_mesh);
    select.surface_pairs = surface ? &*surface : nullptr;
    out.models = selectModel(pairs, out.fit, select);
    addModelSelection(out.json, *out.models);
  }
  out.text = summary.get();
  if (out.refinement) out.text += formatSurfaceRefinement(*out.refinement);
  if (out.models) out.text += formatModelSelection(*out.models);
  return out;
}

std::vector<std::string> fitOutcomeWarnings(const FitOutcome& outcome) {
  std::vector<std::string> all = outcome.fit.warnings;
  all.insert(all.end(), outcome.warnings.begin(), outcome.warnings.end());
  return all;
}

std::string formatFitOutcomeJson(const FitOutcome& outcome) {
  LandmarkSurfaceFields surface;
  if (outcome.refinement) surface = {&outcome.refinement->discrepancy, &outcome.refinement->inconsistent};
  return formatFitJson(outcome.json, outcome.fit, surface);
}

}  // namespace osteoscale
