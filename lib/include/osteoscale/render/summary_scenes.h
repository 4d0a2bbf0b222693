#pragma once
/// @file summary_scenes.h
/// The scenes of osteoscale's summary images, built from results; render.h draws them.

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/meshio/landmark_rules.h"
#include "osteoscale/render/render.h"
#include "osteoscale/scaling/scaling.h"

#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

/// Views along the anatomical axes of @p frame, all round the bone: anterior, lateral,
/// posterior and medial, superior up.
std::vector<ViewSpec> anatomicalViews(const AnatomicalFrame& frame);

/// A bone mesh with its landmarks as labelled spheres, for checking where they lie.
/// @param superior_range  the part of the bone to frame, as fractions of its extent
///                        along the superior axis (0, 1 for the whole bone)
Scene landmarkScene(const TriangleMesh& mesh, const LandmarkSet& landmarks, const AnatomicalFrame& frame,
                    const std::string& title, double superior_low = 0.0, double superior_high = 1.0);

/// Up to @p count views along the axes of @p frame (anatomicalViews()), or, without a
/// frame, along the coordinate axes round the one along which @p mesh is longest (z when
/// there is no mesh): for z, +x, +y, -x, -y.
std::vector<ViewSpec> summaryViews(const std::optional<AnatomicalFrame>& frame, std::size_t count,
                                   const TriangleMesh* mesh = nullptr);

/// One bone's results, as its summary images show them. Pointers, not copies: the data
/// outlive the images.
struct BoneImageData {
  std::string body;
  /// How the images' titles name the bone, e.g. "subject left tibia; atlas tibia_r,
  /// mirrored"; empty: the atlas body's name.
  std::string title;
  const LandmarkSet* specimen_landmarks = nullptr;
  const LandmarkSet* subject_landmarks = nullptr;
  const TriangleMesh* specimen_mesh = nullptr;  ///< may be null: no mesh
  const TriangleMesh* subject_mesh = nullptr;   ///< may be null: no mesh
  const FitResult* fit = nullptr;
  /// The map the specimen goes through: the fit's similarity when null, else the model
  /// the fit chose (affine, thin-plate spline).
  const PointModel* model = nullptr;
  const CrossValidationResult* crossval = nullptr;  ///< may be null: too few landmarks
  std::vector<ViewSpec> views;                      ///< the panels, e.g. summaryViews()
};

/// The subject's bone and landmarks, the mapped specimen over them, and the residuals.
Scene overlayScene(const BoneImageData& bone);

/// The mapped muscle origins, insertions and via points of @p atlas on this bone.
/// @param label_muscles  the muscles to label (specimen or subject names); empty: all,
///                       when there are at most 30 points
Scene attachmentScene(const BoneImageData& bone, const ScaledAtlas& atlas, const std::vector<std::string>& label_muscles);

/// Leave-one-out errors per landmark as bars, the predicted error beside them.
/// Needs bone.crossval.
BarChart crossValidationChart(const BoneImageData& bone);

}  // namespace osteoscale
