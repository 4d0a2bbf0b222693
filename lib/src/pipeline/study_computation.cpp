// The computing stages of `run` (study_computation.h): load, fit, the surface checks,
// cross-validation and the scaled atlas, each a function over the study's bones.

#include "study_computation.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/core/text_fields.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/report/viewer_scene.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <functional>
#include <map>

namespace osteoscale::detail {

namespace fs = std::filesystem;

namespace {

/// @param more_meshes  further parts of the body beyond the source's own (an .osim's geometry)
LoadedSide loadSide(const BoneSource& source, const std::vector<fs::path>& more_meshes = {}) {
  LoadedSide side;
  if (!source.transfer_landmarks) side.landmarks = readLandmarks(source.landmarks, std::nullopt, source.units);
  if (source.mesh.empty()) return side;
  const std::optional<LengthUnit> mesh_units = source.mesh_units ? source.mesh_units : source.units;
  std::vector<TriangleMesh> parts{readMesh(source.mesh, mesh_units)};
  side.bone = parts.front();
  for (const fs::path& extra : source.extra_meshes) parts.push_back(readMesh(extra, mesh_units));
  for (const fs::path& extra : more_meshes) parts.push_back(readMesh(extra));  // .osim geometry: its own unit
  side.mesh = mergeMeshes(parts);
  return side;
}

/// The files of an .osim body's geometry that the specimen side does not already name,
/// found as OpenSim finds them; a missing one is a warning, since only drawing needs it.
std::vector<fs::path> modelGeometry(const OsimModel& model, const Study& study, const StudyBone& bone,
                                    std::vector<Warning>& warnings) {
  std::vector<fs::path> files;
  const OsimBody* body = model.body(bone.body);
  if (body == nullptr) return files;
  const auto same = [](const fs::path& a, const fs::path& b) {
    std::error_code error;
    return !a.empty() && !b.empty() && fs::equivalent(a, b, error);
  };
  for (const OsimGeometry& geometry : body->geometry) {
    const fs::path found = findGeometryFile(study.atlas, geometry.file);
    if (found.empty()) {
      warnings.emplace_back(WarningCode::OsimGeometryMissing,
                            fmt::format("{}: the model's geometry '{}' is neither beside {} nor in its Geometry/ "
                                        "folder; the specimen is drawn without it",
                                        bone.body, geometry.file, study.atlas.string()));
      continue;
    }
    const BoneSource& specimen = bone.specimen;
    const bool named = same(found, specimen.mesh) ||
                       std::any_of(specimen.extra_meshes.begin(), specimen.extra_meshes.end(),
                                   [&](const fs::path& p) { return same(found, p); });
    if (!named) files.push_back(found);
  }
  return files;
}

/// The sides the study states against the atlas body's own (its side token): a right
/// specimen bone under a left body's name would map the other side's muscles, and a
/// subject of the other side needs a mirror.
/// @throws InvalidArgumentError naming the keys to change
void checkSides(const Study& study, const StudyBone& bone) {
  const std::string body_side = study.scaling.side_labels.sideOf(bone.body);
  if (body_side.empty()) return;
  if (!bone.specimen.side.empty() && bone.specimen.side != body_side) {
    throw InvalidArgumentError(fmt::format(
        "[specimen.{}] is a {} bone (side = \"{}\"), but '{}' is a {} body of the atlas: its points are the {} "
        "side's muscles. Name the atlas's {} body, and let the fit mirror it onto the subject",
        bone.body, bone.specimen.side, bone.specimen.side, bone.body, body_side, body_side, bone.specimen.side));
  }
  if (!bone.subject.side.empty() && bone.subject.side != body_side && bone.fit.reflection == ReflectionMode::Forbid) {
    throw InvalidArgumentError(fmt::format(
        "[subject.{}] is a {} bone, but the atlas body '{}' is {} and [fit.{}] forbids a mirror: set reflection = "
        "\"allow\" (or \"force\" with mirror_plane) in [fit.{}]",
        bone.body, bone.subject.side, bone.body, body_side, bone.body, bone.body));
  }
}

/// What the bone's fit asks for, from the study: its fit options, model and surface
/// refinement, and the study's leave-one-out settings.
BoneFitRequest fitRequestOf(const Study& study, const StudyBone& bone, const LoadedSide& specimen,
                            const LoadedSide& subject) {
  BoneFitRequest request;
  request.fit = bone.fit;
  request.model = bone.model;
  request.fle = study.fle;
  request.refine_surface = bone.refine_surface;
  if (bone.refine_surface && (!specimen.bone || !subject.bone)) {
    throw InvalidArgumentError(fmt::format("fit.{}.refine = \"surface\" needs a mesh on both sides; the {} has none",
                                           bone.body, specimen.bone ? "subject" : "specimen"));
  }
  // Both meshes, refined or not, measure the map's error at the attachments (docs/math.md).
  if (specimen.bone && subject.bone) {
    request.source_mesh = &*specimen.bone;
    request.target_mesh = &*subject.bone;
  }
  request.flag_factor = study.flag_factor;
  request.flag_min_distance = study.flag_min_distance;
  request.provenance = {bone.specimen.landmarks.string(),
                        bone.subject.transfer_landmarks ? subject.landmarks.origin : bone.subject.landmarks.string()};
  return request;
}

/// `[subject.<body>] landmarks = "transfer"`: the specimen's landmarks placed on the
/// subject's mesh from the two meshes alone (docs/registration.md, "Landmark transfer").
void transferSubjectLandmarks(const Study& study, BoneRun& b, StudyRun& run) {
  const std::string& body = b.bone->body;
  LandmarkTransferRequest request;
  request.atlas_mesh = &*b.specimen.bone;
  request.atlas_landmarks = &b.specimen.landmarks;
  request.subject_mesh = &*b.subject.bone;
  request.reflection = b.bone->fit.reflection;
  request.side_labels = study.scaling.side_labels;
  b.transfer = transferLandmarks(request);
  const LandmarkTransfer& t = *b.transfer;
  b.subject.landmarks = t.landmarkSet(fmt::format("{} transferred onto {}", b.specimen.landmarks.origin,
                                                  b.subject.bone->origin));
  b.subject.landmarks.file_unit = LengthUnit::Millimetre;
  std::vector<double> errors;
  for (const TransferredLandmark& landmark : t.landmarks) errors.push_back(landmark.error.value);
  run.notes.push_back(fmt::format(
      "{}: the subject's {} landmarks were transferred from the specimen's by the meshes alone ({}{}; mean surface "
      "distance {:.2f} mm, the runner-up pose {:.1f}x worse; predicted errors {:.2f}-{:.2f} mm, median {:.2f})",
      body, t.landmarks.size(), modelKindName(t.model), t.mirrored ? ", mirrored" : "", t.alignment.after.mean,
      t.alignment.decisiveness(), *std::min_element(errors.begin(), errors.end()),
      *std::max_element(errors.begin(), errors.end()), median(errors)));
  appendWarnings(run.warnings, t.warnings, body + ": landmark transfer");
  for (const std::string& note : t.notes) run.notes.push_back(body + ": landmark transfer: " + note);
}

void loadBones(const Study& study, StudyRun& run, bool display_meshes) {
  StageTimer timer(run.timings, "load");
  if (isOsimPath(study.atlas)) run.model = readOsimModel(study.atlas);
  run.bones.resize(study.bones.size());  // in place from here: the display futures hold references
  for (std::size_t i = 0; i < study.bones.size(); ++i) {
    BoneRun& b = run.bones[i];
    b.bone = &study.bones[i];
    const std::vector<fs::path> geometry =
        run.model ? modelGeometry(*run.model, study, *b.bone, run.warnings) : std::vector<fs::path>{};
    b.specimen = loadSide(b.bone->specimen, geometry);
    b.subject = loadSide(b.bone->subject);
    if (b.bone->subject.transfer_landmarks) transferSubjectLandmarks(study, b, run);
    if (display_meshes) run.display.push_back(std::async(std::launch::async, displayMeshesOf, std::cref(b)));
  }
  run.atlas = run.model ? atlasFromModel(*run.model) : readAtlasCsv(study.atlas, study.atlas_units);
  std::vector<std::string> bodies;
  for (const StudyBone& bone : study.bones) bodies.push_back(bone.body);
  checkAtlasBodies(run.atlas, bodies);  // before any fit: a misspelt body would map nothing
}

/// The atlas points on @p body, in the specimen's frame.
std::vector<Eigen::Vector3d> atlasPointsOn(const AtlasTable& atlas, const std::string& body) {
  std::vector<Eigen::Vector3d> points;
  for (const AtlasMuscle& muscle : atlas.muscles) {
    for (const AtlasPoint& point : muscle.points) {
      if (point.body == body && !point.omitted) points.push_back(point.position);
    }
  }
  return points;
}

/// The three checks of one side's mesh: its own defects, the atlas points (specimen side)
/// and the landmarks far from it, one warning for a set that looks like another unit.
/// @return the landmarks' unit warning, when there is one
std::optional<Warning> checkSurface(const Study& study, const BoneRun& b, const LoadedSide& side,
                                    const AtlasTable& atlas, std::vector<Warning>& warnings) {
  const std::string& body = b.bone->body;
  appendWarnings(warnings, side.mesh->warnings, body);
  const SurfaceIndex index(*side.mesh);  // once for the three checks of this mesh
  if (&side == &b.specimen) {
    const std::optional<Warning> units =
        farFromMeshWarning(*side.mesh, index, atlasPointsOn(atlas, body),
                           fmt::format("the atlas points on '{}' of '{}'", body, atlas.origin), atlas.file_unit);
    if (units) warnings.push_back(prefixed("atlas", *units));
  }
  std::vector<Eigen::Vector3d> positions;
  for (const Landmark& landmark : side.landmarks.landmarks) positions.push_back(landmark.position);
  const std::optional<Warning> units = farFromMeshWarning(
      *side.mesh, index, positions, fmt::format("the landmarks of '{}'", side.landmarks.origin), side.landmarks.file_unit);
  if (units) {
    warnings.push_back(prefixed(body, *units));
    return warnings.back();  // one warning for the set, not one per landmark
  }
  for (const auto& d : landmarkSurfaceDistances(index, side.landmarks, study.surface_warning_distance)) {
    if (d.far) {
      warnings.emplace_back(WarningCode::LandmarkOffSurface,
                            fmt::format("{}: landmark '{}' of {} is {:.2f} mm from its mesh surface", body, d.name,
                                        side.landmarks.origin, d.distance));
    }
  }
  return std::nullopt;
}

/// Each bone's similarity fit, or its surface refinement, with what the fit says of
/// itself; then the checks of its meshes.
void fitBones(const Study& study, StudyRun& run) {
  StageTimer timer(run.timings, "fit");
  for (BoneRun& b : run.bones) {
    const std::string& body = b.bone->body;
    b.pairs = matchLandmarks(b.specimen.landmarks, b.subject.landmarks);
    checkSides(study, *b.bone);
    b.request = fitRequestOf(study, *b.bone, b.specimen, b.subject);
    checkBoneFitRequest(b.request);
    // The meshes' checks before the fit, their warnings after its own (as the report lists them).
    std::vector<Warning> surface_warnings;
    for (const LoadedSide* side : {&b.specimen, &b.subject}) {
      if (!side->mesh) continue;
      const std::optional<Warning> units = checkSurface(study, b, *side, run.atlas, surface_warnings);
      if (units && b.bone->refine_surface) {
        throw InvalidArgumentError(fmt::format(
            "{}; the surface refinement needs the landmarks and the mesh in one unit: give [{}.{}] mesh_units (or "
            "units)",
            units->message, side == &b.specimen ? "specimen" : "subject", body));
      }
      // A mesh in another unit than its landmarks says nothing of the map's error.
      if (units) b.request.source_mesh = b.request.target_mesh = nullptr;
    }
    b.fit = fitBoneSimilarity(b.pairs, b.request);
    if (!b.fit.target_shell_note.empty()) run.notes.push_back(body + ": " + b.fit.target_shell_note);
    const FitResult& fit = b.fit.fit;
    appendWarnings(run.warnings, b.fit.refinement_warnings, body);
    appendWarnings(run.warnings, fit.warnings, body);
    const std::string body_side = study.scaling.side_labels.sideOf(body);
    const std::string& subject_side = b.bone->subject.side;
    const bool sides_known = !body_side.empty() && !subject_side.empty();
    const std::string how = b.bone->fit.reflection == ReflectionMode::Force ? "forced" : "chosen by the data";
    if (fit.mirrored && (!sides_known || body_side != subject_side)) {
      // A mirror the sides ask for is a note; one that no stated side asks for is warned
      // about. One that stated sides forbid is the sides' disagreement, below: one cause,
      // one warning.
      const std::string mirror = fmt::format(
          "{}: the fit is a mirror (det R = -1; {}); side labels are swapped in the scaled atlas", body, how);
      if (sides_known) {
        run.notes.push_back(mirror);
      } else {
        run.warnings.emplace_back(WarningCode::FitMirrorUnasked, mirror);
      }
    }
    if (sides_known && (body_side != subject_side) != fit.mirrored) {
      run.warnings.emplace_back(WarningCode::FitSidesDisagree, fmt::format(
          "{}: the fit {} although the subject's bone is {} and the atlas body {}: check [subject.{}] side, and the "
          "landmarks' names on both sides",
          body, fit.mirrored ? fmt::format("mirrors (det R = -1; {})", how) : "does not mirror", subject_side,
          body_side, body));
    }
    if (!fit.unmatched.empty()) {
      run.warnings.emplace_back(WarningCode::LandmarksOneSideOnly,
                                fmt::format("{}: landmarks on one side only, left out: {}", body,
                                            fmt::join(fit.unmatched, ", ")));
    }
    run.warnings.insert(run.warnings.end(), surface_warnings.begin(), surface_warnings.end());
  }
}

/// The median map error at the bone's atlas points, and under a refinement the landmark
/// fit's, which shows what the refinement bought.
void reportAttachmentError(BoneRun& b, const std::vector<Eigen::Vector3d>& points) {
  std::vector<double> now, before;
  for (const Eigen::Vector3d& x : points) {
    now.push_back(b.mapping.mapError(x).value);
    if (!b.fit.landmark_fit_surface_error.empty()) before.push_back(b.fit.landmark_fit_surface_error.errorAt(x).value);
  }
  if (points.empty()) return;
  b.report.attachment_error = median(now);
  b.report.attachment_error_source = b.mapping.mapErrorSource();
  if (!before.empty()) b.report.attachment_error_before_refinement = median(before);
}

/// Each bone's leave-one-out and model choice, the flagged landmarks, and the mapping its
/// points then take.
void crossValidateBones(StudyRun& run) {
  StageTimer timer(run.timings, "crossval");
  for (BoneRun& b : run.bones) {
    const std::string& body = b.bone->body;
    crossValidateBone(b.fit, b.pairs, b.request);
    appendWarnings(run.warnings, b.fit.model_warnings, body);
    b.mapping = boneMapping(b.fit);
    b.report.body = body;
    b.report.provenance = b.request.provenance;
    b.report.fit = b.fit.fit;
    b.report.crossval = b.fit.crossval;
    b.report.crossval_note = b.fit.crossval_note;
    b.report.models = b.fit.models;
    if (b.fit.refinement) b.report.surface_mean = std::pair{b.fit.refinement->before.mean, b.fit.refinement->after.mean};
    reportAttachmentError(b, atlasPointsOn(run.atlas, body));
    if (b.fit.crossval) appendWarnings(run.warnings, b.fit.crossval->warnings, body);
  }
}

/// After the fit, a bone's mapped attachments lie on or near the subject's bone: a median
/// beyond farFromMeshWarning()'s 50 mm means the specimen was not the atlas's bone in the
/// atlas's frame, as when [specimen] and [subject] are swapped; beyond 20 mm is a warning.
/// @throws InvalidArgumentError naming the bone, the distance and the likely causes
void checkMappedPointsOnSubject(const BoneRun& b, const ScaledAtlas& scaled, std::vector<Warning>& warnings) {
  if (!b.subject.bone) return;
  std::vector<double> distances;
  const SurfaceIndex index(*b.subject.bone);
  for (const ScaledMuscle& muscle : scaled.muscles) {
    for (const ScaledPoint& p : muscle.points) {
      if (p.mapped && p.specimen_body == b.bone->body) distances.push_back(index.closest(p.subject).distance);
    }
  }
  const double median_mm = median(distances);
  // On the bundled studies the median is 1.9-9.8 mm (gait2392's quadriceps insertions
  // float above the plateau); swapped roles put it at 85 mm and more.
  constexpr double kNearMm = 20.0, kFarMm = 50.0;
  if (!(median_mm > kNearMm)) return;
  if (!(median_mm > kFarMm)) {
    warnings.emplace_back(WarningCode::AtlasPointsOffSubject, fmt::format(
        "{}: after the fit, the atlas points on '{}' lie a median {:.0f} mm from the subject's bone '{}' (attachments "
        "lie within millimetres of their bone): is the subject's mesh only part of the bone, or the specimen not the "
        "atlas's bone?",
        b.bone->body, b.bone->body, median_mm, b.subject.bone->origin));
    return;
  }
  throw InvalidArgumentError(fmt::format(
      "{}: after the fit, the atlas points on '{}' lie a median {:.0f} mm from the subject's bone '{}', where they "
      "should lie within millimetres of it: the specimen is not the atlas's bone in the atlas's frame. Are "
      "[specimen.{}] and [subject.{}] swapped, or is a unit wrong?",
      b.bone->body, b.bone->body, median_mm, b.subject.bone->origin, b.bone->body, b.bone->body));
}

/// The atlas mapped bone by bone, and the labels the images are asked for checked.
void scaleStudyAtlas(const Study& study, StudyRun& run) {
  StageTimer timer(run.timings, "scale");
  std::map<std::string, BoneMapping> mappings;
  for (const BoneRun& b : run.bones) mappings[b.bone->body] = b.mapping;
  run.scaled = scaleAtlas(run.atlas, mappings, study.scaling);
  for (const BoneRun& b : run.bones) checkMappedPointsOnSubject(b, *run.scaled, run.warnings);
  appendWarnings(run.warnings, run.scaled->warnings, "atlas");
  for (const std::string& note : run.scaled->notes) run.notes.push_back("atlas: " + note);
  for (const std::string& label : study.label_muscles) {
    const bool known = std::any_of(run.scaled->muscles.begin(), run.scaled->muscles.end(), [&](const ScaledMuscle& m) {
      return m.specimen_name == label || m.subject_name == label;
    });
    if (!known) {
      run.warnings.emplace_back(WarningCode::ImagesUnknownLabel,
                                fmt::format("images: label_muscles names '{}', which is no muscle of the atlas ({}); "
                                            "check the spelling, or the side suffix on a mirror",
                                            text::printable(label), study.atlas.string()));
    }
  }
}

}  // namespace

void computeStudy(const Study& study, StudyRun& run, bool display_meshes) {
  loadBones(study, run, display_meshes);
  fitBones(study, run);
  crossValidateBones(run);
  scaleStudyAtlas(study, run);
}

const BoneRun& boneOf(const StudyRun& run, const std::string& body) {
  for (const BoneRun& b : run.bones) {
    if (b.bone->body == body) return b;
  }
  std::string known;
  for (const BoneRun& b : run.bones) known += (known.empty() ? "" : ", ") + b.bone->body;
  throw InvalidArgumentError(fmt::format("the study has no bone '{}' (it fits: {})", body, known));
}

/// The reduction (vtkQuadricDecimation) is the costliest step of drawing: the specimen's
/// and the subject's run on two cores (docs/rendering.md).
DisplayMeshes displayMeshesOf(const BoneRun& b) {
  const auto reduce = [](const std::optional<TriangleMesh>& mesh) {
    return mesh ? std::optional<TriangleMesh>(decimateForDisplay(*mesh, kViewerFacesPerMesh)) : std::nullopt;
  };
  std::future<std::optional<TriangleMesh>> specimen = std::async(std::launch::async, reduce, std::cref(b.specimen.mesh));
  DisplayMeshes display;
  display.subject = reduce(b.subject.mesh);
  display.specimen = specimen.get();
  return display;
}

BoneImageData imageDataOf(const BoneRun& b, const DisplayMeshes& display) {
  BoneImageData data;
  data.body = b.bone->body;
  data.specimen_landmarks = &b.specimen.landmarks;
  data.subject_landmarks = &b.subject.landmarks;
  data.specimen_mesh = display.specimen ? &*display.specimen : nullptr;
  data.subject_mesh = display.subject ? &*display.subject : nullptr;
  data.fit = &b.report.fit;
  data.model = &b.mapping.model;
  data.title = boneTitle(*b.bone, b.mapping.mirrored);
  data.crossval = b.report.crossval ? &*b.report.crossval : nullptr;
  std::optional<AnatomicalFrame> frame;
  const BoneSource& subject = b.bone->subject;
  if (subject.frame && b.subject.mesh) {
    frame = subject.align_long_axis ? alignToLongAxis(*b.subject.mesh, *subject.frame) : *subject.frame;
  }
  data.views = summaryViews(frame, 4, b.subject.mesh ? &*b.subject.mesh : nullptr);  // the overlay takes the first two
  return data;
}

}  // namespace osteoscale::detail
