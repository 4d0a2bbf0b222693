#pragma once
// One bone's interactive 3D view for report.html (private to the pipeline;
// docs/report-viewer.md): what the overlay and attachment images show, as a glTF scene
// and its points.

#include "osteoscale/scaling/scaling.h"
#include "osteoscale/report/study_report.h"
#include "osteoscale/render/summary_scenes.h"

namespace osteoscale::detail {

/// The triangles each of the view's two meshes keeps at most: two bones of a study then
/// take about 2.6 MB of the page, and the surfaces still read as bone at report size.
constexpr Eigen::Index kViewerFacesPerMesh = 20000;

/// The view of @p bone (its subject mesh required) with the mapped attachments of @p atlas
/// that lie on it. Its meshes go into the page as they are: the pipeline gives the display
/// meshes, already reduced to kViewerFacesPerMesh triangles.
BoneViewer boneViewer(const BoneImageData& bone, const ScaledAtlas& atlas);

}  // namespace osteoscale::detail
