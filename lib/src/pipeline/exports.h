#pragma once
// What `run` writes under exports/ for other tools (private to the pipeline module):
// 3D Slicer markups and ParaView point clouds of the mapped attachments and landmarks,
// and the mapped specimen mesh (docs/outputs.md, "Exports").

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/meshio/mesh.h"
#include "osteoscale/scaling/scaling.h"

#include <filesystem>
#include <vector>

namespace osteoscale::detail {

/// One bone's results, as the exports take them.
struct BoneExport {
  std::string body;
  const LandmarkSet* specimen_landmarks = nullptr;
  const LandmarkSet* subject_landmarks = nullptr;
  const FitResult* fit = nullptr;
  const PointModel* model = nullptr;                ///< the map the specimen goes through
  const CrossValidationResult* crossval = nullptr;  ///< may be null
  const TriangleMesh* specimen_mesh = nullptr;      ///< may be null
  LengthUnit subject_unit = LengthUnit::Millimetre;
};

/// Per bone: <body>_attachments.mrk.json and .vtp, <body>_subject_landmarks.mrk.json,
/// <body>_specimen_landmarks_mapped.mrk.json, and <body>_specimen_mapped.vtp and .stl.
/// @return the files written, relative to @p folder
std::vector<std::filesystem::path> writeExports(const std::filesystem::path& folder,
                                                const std::vector<BoneExport>& bones, const ScaledAtlas& atlas);

}  // namespace osteoscale::detail
