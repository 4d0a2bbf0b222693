// Exports for 3D Slicer and ParaView (docs/outputs.md, "Exports").

#include "exports.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh_io.h"

#include <fmt/format.h>

#include <cmath>
#include <map>

namespace osteoscale::detail {

namespace fs = std::filesystem;

namespace {

std::string millimetres(double value) { return std::isfinite(value) ? fmt::format("{:.2f} mm", value) : "n/a"; }

/// "leave-one-out median 13.52 mm, max 28.16 mm", or why there is none.
std::string boneCrossValidation(const BoneExport& bone) {
  if (bone.crossval == nullptr) return "no leave-one-out (fewer than 4 landmarks)";
  return fmt::format("the bone's leave-one-out median {}, max {}", millimetres(bone.crossval->summary.distance.median),
                     millimetres(bone.crossval->summary.distance.max));
}

/// A landmark's own errors: its fit residual and, where it has a fold, the distance at
/// which the others predict it and the TRE predicted there.
std::string landmarkErrors(const BoneExport& bone, const std::string& name) {
  std::string text;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(bone.fit->names.size()); ++i) {
    if (bone.fit->landmarkName(i) == name && bone.fit->weights(i) > 0.0) {
      text = fmt::format("fit residual {}", millimetres(bone.fit->distance(i)));
    }
  }
  if (bone.crossval != nullptr) {
    for (const CrossValidationFold& fold : bone.crossval->folds) {
      if (fold.name != name || fold.degenerate) continue;
      text += fmt::format("{}leave-one-out distance {}, predicted error {}{}", text.empty() ? "" : "; ",
                          millimetres(fold.distance), millimetres(fold.predicted_error), fold.flagged ? " (flagged)" : "");
    }
  }
  return text.empty() ? "not fitted" : text;
}

LandmarkSet withErrors(const BoneExport& bone, const LandmarkSet& set, const PointModel* map) {
  LandmarkSet out = set;
  for (Landmark& landmark : out.landmarks) {
    if (map != nullptr && landmark.position.allFinite()) landmark.position = map->apply(landmark.position);
    landmark.extra = {{"description", landmarkErrors(bone, landmark.name)}};
  }
  return out;
}

/// A mapped attachment's description in Slicer: its predicted error, and the map's error
/// and the anatomical term it is made of, each by name.
std::string attachmentDescription(const ScaledMuscle& muscle, const ScaledPoint& point, const std::string& context) {
  const std::string anatomical =
      point.attachment_sd > 0.0 ? fmt::format(" with attachment SD {}", millimetres(point.attachment_sd)) : "";
  return fmt::format("{} {} on {}: predicted error {} (RMS; map error {} from the {}{}{}); {}", muscle.subject_name,
                     point.role, point.subject_body, millimetres(point.predicted_error), millimetres(point.map_error),
                     point.map_error_source, point.error_extrapolated ? ", extrapolated" : "", anatomical, context);
}

}  // namespace

std::vector<fs::path> writeExports(const fs::path& folder, const std::vector<BoneExport>& bones,
                                   const ScaledAtlas& atlas) {
  fs::create_directories(folder);
  std::vector<fs::path> written;
  const auto write = [&](const fs::path& name, const std::string& text) {
    writeFileAtomically(folder / name, text);
    written.push_back(name);
  };
  for (const BoneExport& bone : bones) {
    // The mapped attachments of this bone, in the subject frame.
    LandmarkSet attachments;
    attachments.origin = bone.body + " attachments";
    PointCloud cloud;
    std::vector<double> predicted, map_errors;
    std::vector<std::string> muscles, roles, bodies;
    const std::string context = boneCrossValidation(bone);
    for (const ScaledMuscle& muscle : atlas.muscles) {
      for (const ScaledPoint& point : muscle.points) {
        if (!point.mapped || point.specimen_body != bone.body) continue;
        Landmark landmark;
        landmark.name = muscle.subject_name + "." + point.role;
        landmark.position = point.subject;
        landmark.extra = {{"description", attachmentDescription(muscle, point, context)}};
        attachments.landmarks.push_back(landmark);
        cloud.points.push_back(point.subject);
        predicted.push_back(point.predicted_error);
        map_errors.push_back(point.map_error);
        muscles.push_back(muscle.subject_name);
        roles.push_back(point.role);
        bodies.push_back(point.subject_body);
      }
    }
    cloud.numbers = {{"predicted_error_mm", predicted}, {"map_error_mm", map_errors}};
    cloud.labels = {{"muscle", muscles}, {"role", roles}, {"body", bodies}};
    write(bone.body + "_attachments.mrk.json", formatSlicerJson(attachments, LengthUnit::Millimetre));
    writePointCloudVtp(folder / (bone.body + "_attachments.vtp"), cloud, LengthUnit::Millimetre);
    written.push_back(bone.body + "_attachments.vtp");
    write(bone.body + "_subject_landmarks.mrk.json",
          formatSlicerJson(withErrors(bone, *bone.subject_landmarks, nullptr), LengthUnit::Millimetre));
    write(bone.body + "_specimen_landmarks_mapped.mrk.json",
          formatSlicerJson(withErrors(bone, *bone.specimen_landmarks, bone.model), LengthUnit::Millimetre));
    if (bone.specimen_mesh != nullptr) {
      const PointModel& model = *bone.model;
      const TriangleMesh mapped =
          mapMesh(*bone.specimen_mesh, [&](const Eigen::Matrix3Xd& v) { return model.apply(v); }, model.mirrored());
      for (const char* extension : {".vtp", ".stl"}) {
        const fs::path name = bone.body + "_specimen_mapped" + extension;
        writeMesh(folder / name, mapped, bone.subject_unit);
        written.push_back(name);
      }
    }
  }
  return written;
}

}  // namespace osteoscale::detail
