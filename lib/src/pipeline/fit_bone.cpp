// One bone's fit (fit_bone.h): the one path of `fit`, Python's fit() and `run`.

#include "osteoscale/pipeline/fit_bone.h"
#include "report/json_documents.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/report/crossval_report.h"
#include "osteoscale/report/model_report.h"
#include "osteoscale/report/surface_report.h"

#include <fmt/format.h>

#include <future>

namespace osteoscale {

void checkBoneFitRequest(const BoneFitRequest& request) {
  if ((request.source_mesh == nullptr) != (request.target_mesh == nullptr)) {
    throw InvalidArgumentError(
        "the meshes come in pairs: the specimen's and the subject's (--source-mesh and --target-mesh; source_mesh and "
        "target_mesh in Python), for the surface refinement and the map's error; give both, or neither");
  }
  if (request.refine_surface && (request.source_mesh == nullptr || request.target_mesh == nullptr)) {
    throw InvalidArgumentError(
        "surface refinement needs both meshes, the specimen's and the subject's (--source-mesh and --target-mesh; "
        "source_mesh and target_mesh in Python)");
  }
  if (request.model == ModelKind::TpsSurface && !request.refine_surface) {
    throw InvalidArgumentError(
        "the tps-surface model is driven by the surface refinement: ask for it (--refine surface; refine=\"surface\" "
        "in Python), with both meshes");
  }
}

const TriangleMesh& subjectSurface(const BoneFit& bone, const BoneFitRequest& request) {
  return bone.target_shell ? *bone.target_shell : *request.target_mesh;
}

BoneFit fitBoneSimilarity(const LandmarkPairs& pairs, const BoneFitRequest& request) {
  BoneFit bone;
  if (request.source_mesh != nullptr && request.target_mesh != nullptr) {
    // A subject mesh of several shells: the fit is about the one the specimen lies on.
    const SimilarityTransform start = fitSimilarity(pairs, request.fit).transform;
    std::optional<ShellChoice> shell = nearestShell(
        *request.source_mesh, *request.target_mesh, pointMapOf(start));
    if (shell) {
      bone.target_shell = std::make_shared<const TriangleMesh>(std::move(shell->mesh));
      bone.target_shell_note = shell->description;
    }
  }
  if (request.refine_surface) {
    bone.refinement = refineBySurface(pairs, *request.source_mesh, subjectSurface(bone, request), request.fit,
                                      request.refinement);
    bone.fit = bone.refinement->fit;
    bone.refinement_warnings = bone.refinement->warnings;
  } else {
    bone.fit = fitSimilarity(pairs, request.fit);
  }
  return bone;
}

namespace {

CrossValidationOptions crossValidationOptions(const BoneFitRequest& request) {
  CrossValidationOptions cv;
  cv.fit = request.fit;
  cv.flag_factor = request.flag_factor;
  cv.flag_min_distance = request.flag_min_distance;
  cv.fle = request.fle;
  return cv;
}

void chooseBySurfaces(BoneFit& bone, const BoneFitRequest& request);

/// Each model's leave-one-out and the choice; the chosen model's folds replace the
/// similarity's when it is another model.
void chooseModel(BoneFit& bone, const LandmarkPairs& pairs, const BoneFitRequest& request,
                 const CrossValidationOptions& cv) {
  std::optional<LandmarkPairs> surface;
  if (bone.refinement) surface = surfaceCorrespondences(*bone.refinement, *request.source_mesh, subjectSurface(bone, request));
  ModelSelectionOptions options;
  options.model = request.model;
  options.crossval = cv;
  options.surface_pairs = surface ? &*surface : nullptr;
  bone.models = selectModel(pairs, bone.fit, options);
  if (bone.models->automatic && request.source_mesh != nullptr && request.target_mesh != nullptr) {
    chooseBySurfaces(bone, request);
  }
  const ModelCandidate& chosen = bone.models->choice();
  if (chosen.kind == ModelKind::Similarity) return;
  bone.crossval = chosen.crossval;
  if (chosen.model.mirrored() != bone.fit.mirrored) {
    bone.model_warnings.emplace_back(WarningCode::ModelMirrorDisagrees,
                                     fmt::format("the {} model {} while the similarity {}", modelKindName(chosen.kind),
                                                 chosen.model.mirrored() ? "mirrors" : "does not mirror",
                                                 bone.fit.mirrored ? "does" : "does not"));
  }
}

/// The surface error model of one candidate's map (the similarity when @p model is none).
SurfaceErrorModel surfaceErrorOf(const PointModel* model, const SimilarityTransform& similarity,
                                 const BoneFitRequest& request, const TriangleMesh& target) {
  const TriangleMesh& source = *request.source_mesh;
  const PointMap start = pointMapOf(similarity);
  if (model == nullptr || model->kind == ModelKind::Similarity) return surfaceErrorModel(start, source, target);
  const PointMap map = [model](const Eigen::Matrix3Xd& x) { return model->apply(x); };
  return model->kind == ModelKind::TpsSurface ? surfaceErrorModel(start, source, target, &map)
                                              : surfaceErrorModel(map, source, target);
}

double medianOverSurface(const SurfaceErrorModel& model) {
  std::vector<double> errors;
  for (Eigen::Index i = 0; i < model.samples.cols(); ++i) errors.push_back(model.errorAt(model.samples.col(i)).value);
  return median(errors);
}

/// `auto` with both meshes: the surfaces measure each model's map where the attachments
/// are, which the landmarks' leave-one-out, carrying their picking error, cannot. Another
/// landmark-driven model than the landmarks' choice is taken only when its median map error over
/// the specimen's surface is lower by more than 5 %, so that a similarity truth keeps
/// the similarity (docs/models.md, "Choosing a model").
void chooseBySurfaces(BoneFit& bone, const BoneFitRequest& request) {
  ModelSelection& selection = *bone.models;
  std::vector<SurfaceErrorModel> models(selection.candidates.size());
  for (std::size_t k = 0; k < selection.candidates.size(); ++k) {
    ModelCandidate& c = selection.candidates[k];
    if (!c.available) continue;
    models[k] = surfaceErrorOf(&c.model, bone.fit.transform, request, subjectSurface(bone, request));
    c.surface_map_error = medianOverSurface(models[k]);
  }
  std::size_t best = selection.chosen;
  for (std::size_t k = 0; k < selection.candidates.size(); ++k) {
    const ModelCandidate& c = selection.candidates[k];
    // tps-surface is driven by closest-point pairs, whose sliding along the surface its own
    // error model can only estimate (docs/math.md): it is chosen by the landmarks alone.
    const bool landmark_driven = c.kind != ModelKind::TpsSurface;
    if (c.available && landmark_driven && c.surface_map_error < 0.95 * selection.candidates[best].surface_map_error) {
      best = k;
    }
  }
  if (best != selection.chosen) {
    selection.rule += fmt::format("; the surfaces measure {}'s map at a median {:.2f} mm over the specimen's surface, "
                                  "{:.2f} mm for {}: {} is chosen",
                                  modelKindName(selection.candidates[best].kind), selection.candidates[best].surface_map_error,
                                  selection.candidates[selection.chosen].surface_map_error,
                                  modelKindName(selection.candidates[selection.chosen].kind),
                                  modelKindName(selection.candidates[best].kind));
    selection.candidates[selection.chosen].chosen = false;
    selection.candidates[best].chosen = true;
    selection.chosen = best;
  }
  bone.surface_error = models[selection.chosen];
}

/// The chosen map's surface error model, and the landmark fit's beside a refinement.
void addSurfaceErrorModels(BoneFit& bone, const BoneFitRequest& request) {
  if (request.source_mesh == nullptr || request.target_mesh == nullptr) return;
  if (bone.surface_error.empty()) {  // chooseBySurfaces() has it already
    bone.surface_error = surfaceErrorOf(bone.models ? &bone.models->choice().model : nullptr, bone.fit.transform, request,
                                        subjectSurface(bone, request));
  }
  if (bone.refinement) {
    bone.landmark_fit_surface_error =
        surfaceErrorOf(nullptr, bone.refinement->landmark_fit.transform, request, subjectSurface(bone, request));
  }
}

}  // namespace

void crossValidateBone(BoneFit& bone, const LandmarkPairs& pairs, const BoneFitRequest& request) {
  const CrossValidationOptions cv = crossValidationOptions(request);
  bone.given_fle = request.fle;
  const Eigen::Index weighted = bone.fit.usedLandmarks();
  if (weighted < 4) {
    bone.crossval_note = fmt::format("No cross-validation: {} landmarks, and leave-one-out needs 4.", weighted);
    // A model asked for by name says itself why it cannot be had; auto keeps the similarity.
    if (request.model && *request.model != ModelKind::Similarity) chooseModel(bone, pairs, request, cv);
    addSurfaceErrorModels(bone, request);
    return;
  }
  bone.crossval = leaveOneOut(pairs, cv);
  if (request.model != ModelKind::Similarity) chooseModel(bone, pairs, request, cv);
  addSurfaceErrorModels(bone, request);
}

BoneFit fitBone(const LandmarkPairs& pairs, const BoneFitRequest& request) {
  checkBoneFitRequest(request);
  BoneFit bone = fitBoneSimilarity(pairs, request);
  crossValidateBone(bone, pairs, request);
  return bone;
}

BoneMapping boneMapping(const BoneFit& bone) {
  BoneMapping mapping = BoneMapping::fromFit(bone.fit);
  mapping.surface_error = bone.surface_error;
  if (!bone.crossval) {
    if (bone.given_fle) mapping.error_fle = *bone.given_fle, mapping.error_fle_source = "given";
    return mapping;
  }
  // The attachments' predicted errors take the FLE that leave-one-out measured.
  mapping.error_fle = bone.crossval->fle;
  mapping.error_fle_source = bone.crossval->fle_source;
  if (bone.models) {
    const PointModel& chosen = bone.models->choice().model;
    mapping.model = chosen;
    mapping.mirrored = chosen.mirrored();
    mapping.model.fiducials = mapping.fiducials;
  }
  return mapping;
}

namespace {

/// The fit JSON but for its landmarks, which formatFitJson() writes one at a time.
nlohmann::json boneFitJsonWithoutLandmarks(const BoneFit& bone, const BoneFitRequest& request) {
  nlohmann::json json = fitToJsonWithoutLandmarks(bone.fit, request.provenance);
  if (bone.target_shell) json["target_shell"] = {{"mesh", bone.target_shell->origin}, {"note", bone.target_shell_note}};
  if (bone.refinement) addSurfaceRefinement(json, *bone.refinement);
  if (bone.crossval) {
    addPredictionFle(json, bone.crossval->fle, bone.crossval->fle_source);
  } else if (bone.given_fle) {
    addPredictionFle(json, *bone.given_fle, "given");
  }
  if (bone.models) addModelSelection(json, *bone.models);
  addSurfaceErrorModel(json, bone.surface_error);
  json["warnings"] = warningsToJson(boneFitWarnings(bone));
  if (bone.models && bone.refinement && bone.models->choice().kind != ModelKind::Similarity) {
    // How far the chosen model brings the specimen's surface, beside the refined similarity.
    const PointModel& model = bone.models->choice().model;
    json["surface"]["model_after"] = surfaceDistanceJson(symmetricSurfaceDistance(
        mapMesh(*request.source_mesh, [&](const Eigen::Matrix3Xd& v) { return model.apply(v); }, model.mirrored()),
        subjectSurface(bone, request)));
  }
  return json;
}

}  // namespace

std::string formatBoneFitJson(const BoneFit& bone, const BoneFitRequest& request) {
  LandmarkSurfaceFields surface;
  if (bone.refinement) surface = {&bone.refinement->discrepancy, &bone.refinement->inconsistent};
  return formatFitJson(boneFitJsonWithoutLandmarks(bone, request), bone.fit, surface);
}

std::string boneFitText(const BoneFit& bone, const std::string& summary) {
  std::string text = summary;
  if (bone.target_shell) text += "shell    " + bone.target_shell_note + "\n";
  if (bone.refinement) text += formatSurfaceRefinement(*bone.refinement);
  if (bone.models) text += formatModelSelection(*bone.models);
  return text;
}

FormattedBoneFit fitAndFormatBone(const LandmarkPairs& pairs, const BoneFitRequest& request, bool with_json) {
  checkBoneFitRequest(request);
  FormattedBoneFit out;
  out.bone = fitBoneSimilarity(pairs, request);
  // The summary's table, a row a landmark, on a second thread while leave-one-out runs:
  // for 10^6 landmarks the two are of a size (docs/performance.md).
  std::future<std::string> summary =
      std::async(std::launch::async, [&] { return formatFitSummary(out.bone.fit, request.provenance); });
  crossValidateBone(out.bone, pairs, request);
  if (with_json) out.json = formatBoneFitJson(out.bone, request);
  out.text = boneFitText(out.bone, summary.get());
  return out;
}

std::vector<Warning> boneFitWarnings(const BoneFit& bone) {
  std::vector<Warning> all = bone.fit.warnings;
  appendWarnings(all, bone.refinement_warnings);
  appendWarnings(all, bone.model_warnings);
  if (bone.crossval) appendWarnings(all, bone.crossval->warnings);
  return all;
}

}  // namespace osteoscale
