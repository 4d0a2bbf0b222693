#pragma once
// What `run` computes before it writes anything (private to the pipeline): each bone
// loaded, fitted, checked and cross-validated, and the scaled atlas. pipeline.cpp then
// writes, draws and reports it.

#include "osteoscale/core/stage_timer.h"
#include "osteoscale/opensim/opensim.h"
#include "osteoscale/pipeline/fit_bone.h"
#include "osteoscale/registration/landmark_transfer.h"
#include "osteoscale/pipeline/study.h"
#include "osteoscale/render/summary_scenes.h"
#include "osteoscale/report/study_report.h"

#include <future>
#include <optional>
#include <string>
#include <vector>

namespace osteoscale::detail {

struct LoadedSide {
  LandmarkSet landmarks;
  std::optional<TriangleMesh> mesh;   ///< every part of the body, as one
  std::optional<TriangleMesh> bone;   ///< the bone itself, the first part: what surface refinement fits
};

/// One bone of a study, through every stage.
struct BoneRun {
  const StudyBone* bone = nullptr;
  LoadedSide specimen, subject;
  LandmarkPairs pairs;     ///< the two sides matched by name, once
  BoneFitRequest request;  ///< its meshes point into specimen and subject
  BoneFit fit;
  BoneReport report;
  BoneMapping mapping;
  /// `landmarks = "transfer"`: how the subject's landmarks were placed.
  std::optional<LandmarkTransfer> transfer;
};

/// A bone's meshes as its pictures need them: at most kViewerFacesPerMesh triangles each,
/// made once for its images and its 3D view (docs/rendering.md).
struct DisplayMeshes {
  std::optional<TriangleMesh> specimen, subject;
};

/// Everything a study computes before anything is written.
struct StudyRun {
  std::optional<OsimModel> model;  ///< when the atlas is an OpenSim model
  AtlasTable atlas;
  std::vector<BoneRun> bones;
  /// bones[k]'s display meshes, reduced on other threads from when its meshes are loaded,
  /// when the study draws images (declared after bones, so that they end before it does).
  std::vector<std::future<DisplayMeshes>> display;
  std::optional<ScaledAtlas> scaled;
  std::vector<Warning> warnings;
  std::vector<std::string> notes;  ///< what was done as asked (RunResult::notes)
  StageTimings timings;
};

/// The stages load, fit (with the surface checks), crossval and scale.
/// @param display_meshes  start reducing each bone's meshes for its images (StudyRun::display)
///                        as soon as they are loaded: they need no fit, and the fits,
///                        checks and cross-validation leave the machine's other cores idle
void computeStudy(const Study& study, StudyRun& run, bool display_meshes);

/// The bone of @p run fitted to atlas body @p body. @throws InvalidArgumentError naming the bones
const BoneRun& boneOf(const StudyRun& run, const std::string& body);

/// The reduced meshes of one bone (the specimen's and the subject's, on two cores).
DisplayMeshes displayMeshesOf(const BoneRun& bone);

/// One bone's results as its summary images take them, drawn with @p display's meshes.
BoneImageData imageDataOf(const BoneRun& bone, const DisplayMeshes& display);

}  // namespace osteoscale::detail
