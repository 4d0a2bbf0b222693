// osteoscale run: load -> fit per bone -> cross-validation -> scaled atlas -> images ->
// report, staged in a sibling folder and moved into place at the end.

#include "osteoscale/core/version.h"
#include "osteoscale/pipeline/pipeline.h"
#include "osteoscale/opensim/opensim.h"
#include "osteoscale/registration/registration.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/crossval/crossval.h"
#include "osteoscale/report/crossval_report.h"
#include "osteoscale/core/error.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/report/study_report.h"
#include "osteoscale/render/summary_scenes.h"
#include "osteoscale/core/text_fields.h"

#include "exports.h"
#include "osteoscale/pipeline/provenance.h"
#include "osteoscale/report/viewer_scene.h"
#include "osteoscale/report/model_report.h"
#include "osteoscale/report/surface_report.h"
#include "folder_swap.h"

#include <fmt/format.h>
#include <mutex>
#include <fmt/ranges.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <ctime>
#include <functional>
#include <future>
#include <map>
#include <random>
#include <set>
#include <unistd.h>

namespace osteoscale {

namespace fs = std::filesystem;

namespace {

std::string isoTimeNow() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

/// run.json: what made this folder (docs/outputs.md). Its "tool" key is the marker that
/// lets a later run replace the folder.
nlohmann::json runRecord(const Study& study, const RunOptions& options, const std::vector<fs::path>& inputs,
                         const fs::path& staged, const std::string& started) {
  nlohmann::json record;
  record["tool"] = "osteoscale";
  record["version"] = version();
  record["command"] = options.command;
  record["study"] = study.file.string();
  record["started"] = started;
  record["finished"] = isoTimeNow();
  record["host"] = detail::hostSystem();
  // Every file read and written, by its SHA-256, so that a figure can be traced back to
  // exactly the data that made it.
  record["inputs"] = nlohmann::json::array();
  std::error_code ec;
  for (const fs::path& input : inputs) {
    const auto bytes = fs::file_size(input, ec);
    record["inputs"].push_back({{"path", input.string()}, {"bytes", ec ? 0 : bytes}, {"sha256", detail::sha256Hex(input)}});
  }
  std::vector<std::string> outputs;
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(staged, ec)) {
    if (entry.is_regular_file(ec) && entry.path().filename().string()[0] != '.') {
      outputs.push_back(entry.path().lexically_relative(staged).string());
    }
  }
  std::sort(outputs.begin(), outputs.end());
  record["outputs"] = nlohmann::json::array();
  for (const std::string& output : outputs) {
    record["outputs"].push_back({{"path", output}, {"sha256", detail::sha256Hex(staged / output)}});
  }
  if (!options.batch.is_null()) record["batch"] = options.batch;
  record["bones"] = nlohmann::json::object();
  for (const StudyBone& bone : study.bones) {
    record["bones"][bone.body] = {{"mode", fitModeName(bone.fit.mode)},
                                  {"reflection", reflectionModeName(bone.fit.reflection)},
                                  {"mirror_plane", mirrorPlaneName(bone.fit.mirror_plane)},
                                  {"refine", bone.refine_surface ? "surface" : "none"}};
  }
  return record;
}

class Stopwatch {
 public:
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double seconds = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return seconds;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

struct LoadedSide {
  LandmarkSet landmarks;
  std::optional<TriangleMesh> mesh;   ///< every part of the body, as one
  std::optional<TriangleMesh> bone;   ///< the bone itself, the first part: what surface refinement fits
};

struct BoneWork {
  const StudyBone* bone = nullptr;
  LoadedSide specimen, subject;
  LandmarkPairs pairs;  ///< the two sides matched by name, once
  std::optional<SurfaceRefinement> refinement;
  std::optional<ModelSelection> models;  ///< when the study asks for another model than the similarity, or auto
  BoneReport report;
  BoneMapping mapping;
};

/// @param more_meshes  further parts of the body beyond the source's own (an .osim's geometry)
LoadedSide loadSide(const BoneSource& source, const std::vector<fs::path>& more_meshes = {}) {
  LoadedSide side;
  side.landmarks = readLandmarks(source.landmarks, std::nullopt, source.units);
  if (source.mesh.empty()) return side;
  std::vector<TriangleMesh> parts{readMesh(source.mesh, source.units)};
  side.bone = parts.front();
  for (const fs::path& extra : source.extra_meshes) parts.push_back(readMesh(extra, source.units));
  for (const fs::path& extra : more_meshes) parts.push_back(readMesh(extra));  // .osim geometry: its own unit
  side.mesh = mergeMeshes(parts);
  return side;
}

/// The files of an .osim body's geometry that the specimen side does not already name,
/// found as OpenSim finds them; a missing one is a warning, since only drawing needs it.
std::vector<fs::path> modelGeometry(const OsimModel& model, const Study& study, const StudyBone& bone,
                                    std::vector<std::string>& warnings) {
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
      warnings.push_back(fmt::format("{}: the model's geometry '{}' is neither beside {} nor in its Geometry/ folder; "
                                     "the specimen is drawn without it",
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

/// A bone's meshes as its pictures need them: at most detail::kViewerFacesPerMesh
/// triangles each, made once for its images and its 3D view (docs/rendering.md). A
/// 1600 x 900 image shows a bone in panels a few hundred pixels wide, where 20,000
/// triangles look as 60,000 do, and are a third of the work to shade and colour.
struct DisplayMeshes {
  std::optional<TriangleMesh> specimen, subject;
};

/// The reduction (vtkQuadricDecimation) is the costliest step of drawing, 0.27 s for a
/// 60,000-triangle tibia here: the specimen's and the subject's run on two cores.
DisplayMeshes displayMeshesOf(const BoneWork& w) {
  const auto reduce = [](const std::optional<TriangleMesh>& mesh) {
    return mesh ? std::optional<TriangleMesh>(decimateForDisplay(*mesh, detail::kViewerFacesPerMesh)) : std::nullopt;
  };
  std::future<std::optional<TriangleMesh>> specimen = std::async(std::launch::async, reduce, std::cref(w.specimen.mesh));
  DisplayMeshes display;
  display.subject = reduce(w.subject.mesh);
  display.specimen = specimen.get();
  return display;
}

/// One bone's results as its summary images take them, drawn with @p display's meshes.
BoneImageData imageDataOf(const BoneWork& w, const DisplayMeshes& display) {
  BoneImageData data;
  data.body = w.bone->body;
  data.specimen_landmarks = &w.specimen.landmarks;
  data.subject_landmarks = &w.subject.landmarks;
  data.specimen_mesh = display.specimen ? &*display.specimen : nullptr;
  data.subject_mesh = display.subject ? &*display.subject : nullptr;
  data.fit = &w.report.fit;
  data.model = &w.mapping.model;
  data.title = boneTitle(*w.bone, w.mapping.mirrored);
  data.crossval = w.report.crossval ? &*w.report.crossval : nullptr;
  std::optional<AnatomicalFrame> frame;
  const BoneSource& subject = w.bone->subject;
  if (subject.frame && w.subject.mesh) {
    frame = subject.align_long_axis ? alignToLongAxis(*w.subject.mesh, *subject.frame) : *subject.frame;
  }
  data.views = summaryViews(frame, 4, w.subject.mesh ? &*w.subject.mesh : nullptr);  // the overlay takes the first two
  return data;
}

/// Everything a study computes before anything is written.
struct Computation {
  std::optional<OsimModel> model;  ///< when the atlas is an OpenSim model
  std::vector<BoneWork> work;
  /// work[k]'s display meshes, reduced on other threads from when its meshes are loaded,
  /// when the study draws images (declared after work, so that they end before it does).
  std::vector<std::future<DisplayMeshes>> display;
  std::optional<ScaledAtlas> scaled;
  std::vector<std::string> warnings;
  std::vector<std::pair<std::string, double>> timings;
};

/// @param display_meshes  start reducing each bone's meshes for its images (Computation::display)
///                        as soon as they are loaded: they need no fit, and the fits,
///                        checks and cross-validation leave the machine's other cores idle
Computation compute(const Study& study, bool display_meshes = false) {
  Computation c;
  Stopwatch clock;
  std::vector<BoneWork>& work = c.work;
  if (isOsimPath(study.atlas)) c.model = readOsimModel(study.atlas);
  work.resize(study.bones.size());
  for (std::size_t i = 0; i < study.bones.size(); ++i) {
    work[i].bone = &study.bones[i];
    const std::vector<fs::path> geometry =
        c.model ? modelGeometry(*c.model, study, study.bones[i], c.warnings) : std::vector<fs::path>{};
    work[i].specimen = loadSide(study.bones[i].specimen, geometry);
    work[i].subject = loadSide(study.bones[i].subject);
    if (display_meshes) c.display.push_back(std::async(std::launch::async, displayMeshesOf, std::cref(work[i])));
  }
  const AtlasTable atlas = c.model ? atlasFromModel(*c.model) : readAtlasCsv(study.atlas, study.atlas_units);
  c.timings.emplace_back("load", clock.lap());

  std::map<std::string, BoneMapping> mappings;
  for (BoneWork& w : work) {
    const StudyBone& bone = *w.bone;
    w.report.body = bone.body;
    w.report.provenance = {bone.specimen.landmarks.string(), bone.subject.landmarks.string()};
    w.pairs = matchLandmarks(w.specimen.landmarks, w.subject.landmarks);
    if (bone.refine_surface) {
      if (!w.specimen.bone || !w.subject.bone) {
        throw InvalidArgumentError(fmt::format("fit.{}.refine = \"surface\" needs a mesh on both sides; the {} has none",
                                               bone.body, w.specimen.bone ? "subject" : "specimen"));
      }
      w.refinement = refineBySurface(w.pairs, *w.specimen.bone, *w.subject.bone, bone.fit);
      w.report.fit = w.refinement->fit;
      for (const std::string& warning : w.refinement->warnings) c.warnings.push_back(bone.body + ": " + warning);
    } else {
      w.report.fit = fitSimilarity(w.pairs, bone.fit);
    }
    w.mapping = BoneMapping::fromFit(w.report.fit);
    mappings[bone.body] = w.mapping;
    for (const std::string& warning : w.report.fit.warnings) c.warnings.push_back(bone.body + ": " + warning);
    if (w.report.fit.mirrored) {
      c.warnings.push_back(fmt::format("{}: the fit is a mirror (det R = -1; {}); side labels are swapped in the "
                                       "scaled atlas",
                                       bone.body,
                                       bone.fit.reflection == ReflectionMode::Force ? "forced" : "chosen by the data"));
    }
    if (!w.report.fit.unmatched.empty()) {
      c.warnings.push_back(fmt::format("{}: landmarks on one side only, left out: {}", bone.body,
                                       fmt::join(w.report.fit.unmatched, ", ")));
    }
    for (const auto* side : {&w.specimen, &w.subject}) {
      if (!side->mesh) continue;
      for (const std::string& warning : side->mesh->warnings) c.warnings.push_back(bone.body + ": " + warning);
      const SurfaceIndex index(*side->mesh);  // once for the three checks of this mesh
      if (side == &w.specimen) {
        std::vector<Eigen::Vector3d> attachments;
        for (const AtlasMuscle& muscle : atlas.muscles) {
          for (const AtlasPoint& point : muscle.points) {
            if (point.body == bone.body && !point.omitted) attachments.push_back(point.position);
          }
        }
        const std::string units =
            farFromMeshWarning(*side->mesh, index, attachments,
                               fmt::format("the atlas points on '{}' of '{}'", bone.body, atlas.origin), atlas.file_unit);
        if (!units.empty()) c.warnings.push_back("atlas: " + units);
      }
      std::vector<Eigen::Vector3d> positions;
      for (const Landmark& landmark : side->landmarks.landmarks) positions.push_back(landmark.position);
      const std::string units = farFromMeshWarning(*side->mesh, index, positions,
                                                   fmt::format("the landmarks of '{}'", side->landmarks.origin),
                                                   side->landmarks.file_unit);
      if (!units.empty()) {
        c.warnings.push_back(bone.body + ": " + units);
        continue;  // one warning for the set, not one per landmark
      }
      for (const auto& d : landmarkSurfaceDistances(index, side->landmarks, study.surface_warning_distance)) {
        if (d.far) {
          c.warnings.push_back(fmt::format("{}: landmark '{}' of {} is {:.2f} mm from its mesh surface", bone.body,
                                           d.name, side->landmarks.origin, d.distance));
        }
      }
    }
  }
  c.timings.emplace_back("fit", clock.lap());

  for (BoneWork& w : work) {
    const Eigen::Index weighted = w.report.fit.usedLandmarks();
    if (weighted < 4) {
      w.report.crossval_note = fmt::format("No cross-validation: {} landmarks, and leave-one-out needs 4.", weighted);
      continue;
    }
    CrossValidationOptions cv;
    cv.fit = w.bone->fit;
    cv.flag_factor = study.flag_factor;
    cv.flag_min_distance = study.flag_min_distance;
    cv.fle = study.fle;
    w.report.crossval = leaveOneOut(w.pairs, cv);
    // The attachments' predicted errors take the FLE that leave-one-out measured.
    w.mapping.error_fle = w.report.crossval->fle;
    w.mapping.error_fle_source = w.report.crossval->fle_source;
    if (w.bone->model != ModelKind::Similarity) {
      // Another model, or auto: each model's leave-one-out, and the choice (docs/models.md).
      std::optional<LandmarkPairs> surface;
      if (w.refinement) surface = surfaceCorrespondences(*w.refinement, *w.specimen.bone, *w.subject.bone);
      ModelSelectionOptions options;
      options.model = w.bone->model;
      options.crossval = cv;
      options.surface_pairs = surface ? &*surface : nullptr;
      w.models = selectModel(w.pairs, w.report.fit, options);
      const ModelCandidate& chosen = w.models->choice();
      w.mapping.model = chosen.model;
      w.mapping.mirrored = chosen.model.mirrored();
      w.mapping.model.fiducials = w.mapping.fiducials;
      if (chosen.kind != ModelKind::Similarity) {
        w.report.crossval = chosen.crossval;  // the report's folds are the chosen model's
        w.mapping.error_fle = chosen.crossval.fle;
        w.mapping.error_fle_source = chosen.crossval.fle_source;
        if (chosen.model.mirrored() != w.report.fit.mirrored) {
          c.warnings.push_back(fmt::format("{}: the {} model {} while the similarity {}", w.bone->body,
                                           modelKindName(chosen.kind), chosen.model.mirrored() ? "mirrors" : "does not mirror",
                                           w.report.fit.mirrored ? "does" : "does not"));
        }
      }
      w.report.models = w.models;
    }
    mappings[w.bone->body] = w.mapping;
    for (const CrossValidationFold& fold : w.report.crossval->folds) {
      if (fold.flagged) {
        c.warnings.push_back(fmt::format("{}: landmark '{}' is predicted {:.1f} mm from where it was measured "
                                         "(> {:g} x the median): likely misplaced or mislabelled",
                                         w.bone->body, fold.name, fold.distance, study.flag_factor));
      }
      if (fold.degenerate) c.warnings.push_back(fmt::format("{}: {}", w.bone->body, fold.degenerate_reason));
    }
  }
  c.timings.emplace_back("crossval", clock.lap());

  c.scaled = scaleAtlas(atlas, mappings, study.scaling);
  for (const std::string& warning : c.scaled->warnings) c.warnings.push_back("atlas: " + warning);
  for (const std::string& label : study.label_muscles) {
    const bool known = std::any_of(c.scaled->muscles.begin(), c.scaled->muscles.end(), [&](const ScaledMuscle& m) {
      return m.specimen_name == label || m.subject_name == label;
    });
    if (!known) {
      c.warnings.push_back(fmt::format("images: label_muscles names '{}', which is no muscle of the atlas ({}); "
                                       "check the spelling, or the side suffix on a mirror",
                                       text::printable(label), study.atlas.string()));
    }
  }
  c.timings.emplace_back("scale", clock.lap());
  return c;
}

const BoneWork& boneOf(const Computation& c, const std::string& body) {
  for (const BoneWork& w : c.work) {
    if (w.bone->body == body) return w;
  }
  std::string known;
  for (const BoneWork& w : c.work) known += (known.empty() ? "" : ", ") + w.bone->body;
  throw InvalidArgumentError(fmt::format("the study has no bone '{}' (it fits: {})", body, known));
}

/// @param bone  imageDataOf(w), computed once for all of the bone's images
/// @param writer  where the PNG is encoded and written (on another thread), or null: here
void renderImage(const BoneWork& w, const BoneImageData& bone, const Computation& c, SummaryImage image,
                 ImageSize size, const std::vector<std::string>& label_muscles, const fs::path& png,
                 ImageWriter* writer = nullptr) {
  switch (image) {
    case SummaryImage::Overlay: renderScene(overlayScene(bone), size, png, writer); return;
    case SummaryImage::Attachments:
      renderScene(attachmentScene(bone, *c.scaled, label_muscles), size, png, writer);
      return;
    case SummaryImage::CrossValidation:
      if (!w.report.crossval) throw InvalidArgumentError(fmt::format("{}: {}", w.bone->body, w.report.crossval_note));
      renderBarChart(crossValidationChart(bone), {size.width, size.height * 2 / 3}, png, writer);
      return;
  }
}

/// model/scaled.osim, and beside it each fitted body's geometry mapped by its fit (in
/// metres, as OpenSim reads .vtp), which the model's mesh_file entries then name.
void writeScaledModel(const OsimModel& model, const Study& study, const Computation& c, const fs::path& folder,
                      std::vector<std::string>& warnings) {
  fs::create_directories(folder);
  std::map<std::string, BoneMapping> mappings;
  ScaledModelOptions options;
  options.side_labels = study.scaling.side_labels;
  for (const BoneWork& w : c.work) {
    mappings[w.bone->body] = w.mapping;
    const OsimBody* body = model.body(w.bone->body);
    if (body == nullptr || body->geometry.empty()) continue;
    std::vector<std::pair<fs::path, TriangleMesh>> mapped;
    for (const OsimGeometry& geometry : body->geometry) {
      const fs::path found = findGeometryFile(study.atlas, geometry.file);
      if (found.empty()) break;
      const std::string name = fs::path(geometry.file).stem().string() + "_mapped.vtp";
      const PointModel& bone_model = w.mapping.model;
      mapped.emplace_back(name, mapMesh(readMesh(found), [&](const Eigen::Matrix3Xd& v) { return bone_model.apply(v); },
                                        bone_model.mirrored()));
    }
    if (mapped.size() != body->geometry.size()) {
      warnings.push_back(fmt::format("model: body '{}' keeps its geometry names, as not all of its meshes were found",
                                     body->name));
      continue;
    }
    std::vector<std::string>& names = options.geometry[w.bone->body];
    for (const auto& [name, mesh] : mapped) {
      writeMesh(folder / name, mesh, LengthUnit::Metre);
      names.push_back(name.string());
    }
  }
  const ScaledModel scaled = scaleModel(model, mappings, options);
  writeFileAtomically(folder / "scaled.osim", scaled.text);
  for (const std::string& note : scaled.notes) warnings.push_back("model: " + note);
}

}  // namespace

void renderStudyImage(const Study& study, const std::string& body, SummaryImage image, ImageSize size,
                      const fs::path& png) {
  checkOutputsAreNotInputs({png}, studyInputs(study));
  const Computation c = compute(study);
  const BoneWork& w = boneOf(c, body);
  const DisplayMeshes display = displayMeshesOf(w);
  renderImage(w, imageDataOf(w, display), c, image, size, study.label_muscles, png);
}

RunResult runStudy(const Study& study, const RunOptions& options) {
  const std::string started = isoTimeNow();
  Stopwatch clock;
  const fs::path destination = detail::normalisedOutputFolder(options.output.value_or(study.output));
  const std::vector<fs::path> inputs = studyInputs(study);
  detail::checkOutputFolder(destination, inputs);
  RunResult result;
  result.timings.emplace_back("prepare", clock.lap());  // the inputs listed, the output folder checked
  // The display meshes are reduced on other threads from when they are loaded, while the
  // study is computed, its files written and its charts drawn, which do not need them.
  Computation c = compute(study, options.render);
  result.timings.insert(result.timings.end(), c.timings.begin(), c.timings.end());
  result.warnings = c.warnings;
  clock.lap();  // the write stage starts here, with the staging folder
  if (!destination.parent_path().empty()) fs::create_directories(destination.parent_path());
  detail::StagingFolder staging(destination);
  const fs::path out = staging.path();
  for (const char* sub : {"fits", "crossval", "atlas", "images", "exports"}) fs::create_directories(out / sub);

  std::vector<BoneWork>& work = c.work;
  const ScaledAtlas& scaled = *c.scaled;
  std::set<LengthUnit> subject_units;
  for (const BoneWork& w : work) {
    const std::string& body = w.bone->body;
    subject_units.insert(w.subject.landmarks.file_unit);
    nlohmann::json fit_json = fitToJson(w.report.fit, w.report.provenance);
    if (w.refinement) addSurfaceRefinement(fit_json, *w.refinement);
    if (w.report.crossval) addPredictionFle(fit_json, w.report.crossval->fle, w.report.crossval->fle_source);
    if (w.models) addModelSelection(fit_json, *w.models);
    if (w.models && w.refinement && w.models->choice().kind != ModelKind::Similarity) {
      // How far the chosen model brings the specimen's surface, beside the refined similarity.
      const PointModel& model = w.models->choice().model;
      fit_json["surface"]["model_after"] = surfaceDistanceJson(symmetricSurfaceDistance(
          mapMesh(*w.specimen.bone, [&](const Eigen::Matrix3Xd& v) { return model.apply(v); }, model.mirrored()),
          *w.subject.bone));
    }
    writeFileAtomically(out / "fits" / (body + ".json"), formatJson(fit_json));
    writeFileAtomically(out / "fits" / (body + ".txt"),
                        formatFitSummary(w.report.fit, w.report.provenance) +
                            (w.refinement ? formatSurfaceRefinement(*w.refinement) : std::string()) +
                            (w.models ? formatModelSelection(*w.models) : std::string()));
    if (w.models) {
      // Every model's folds beside the chosen one's (crossval/<bone>.*).
      for (const ModelCandidate& candidate : w.models->candidates) {
        if (!candidate.available || candidate.crossval.folds.empty()) continue;
        const std::string stem = (out / "crossval" / (body + "." + std::string(modelKindName(candidate.kind)))).string();
        writeFileAtomically(stem + ".json", formatJson(crossValidationToJson(candidate.crossval)));
        writeFileAtomically(stem + ".csv", formatCrossValidationCsv(candidate.crossval));
      }
    }
    if (w.report.crossval) {
      const std::string stem = (out / "crossval" / body).string();
      writeFileAtomically(stem + ".csv", formatCrossValidationCsv(*w.report.crossval));
      writeFileAtomically(stem + ".json", formatJson(crossValidationToJson(*w.report.crossval)));
      writeFileAtomically(stem + ".md", formatCrossValidationMarkdown(*w.report.crossval, body));
    }
  }
  const LengthUnit atlas_unit = subject_units.size() == 1 ? *subject_units.begin() : LengthUnit::Millimetre;
  writeFileAtomically(out / "atlas" / "scaled.csv", formatScaledAtlasCsv(scaled, atlas_unit));
  writeFileAtomically(out / "atlas" / "scaled.json", formatJson(scaledAtlasToJson(scaled)));
  std::vector<detail::BoneExport> exports;
  for (const BoneWork& w : work) {
    exports.push_back({w.bone->body, &w.specimen.landmarks, &w.subject.landmarks, &w.report.fit, &w.mapping.model,
                       w.report.crossval ? &*w.report.crossval : nullptr, w.specimen.mesh ? &*w.specimen.mesh : nullptr,
                       w.subject.landmarks.file_unit});
  }
  detail::writeExports(out / "exports", exports, scaled);
  if (c.model) writeScaledModel(*c.model, study, c, out / "model", result.warnings);
  result.wrote_model = c.model.has_value();
  result.timings.emplace_back("write", clock.lap());  // fits, cross-validation, the atlas, exports, the model

  // VTK's rendering and its text renderer keep global state: a batch running subjects on
  // several threads draws one study at a time. The wait for the other's drawing is a stage
  // of its own, so that the render stage is this study's drawing alone.
  static std::mutex render_mutex;
  std::unique_lock<std::mutex> one_at_a_time(render_mutex, std::defer_lock);
  if (options.render) one_at_a_time.lock();
  result.timings.emplace_back("wait", clock.lap());
  // Each image's PNG is encoded and written on a thread of its own while the next is drawn
  // (after staging, so that no write outlives its folder).
  ImageWriter png_writer;
  if (options.render) {
    for (std::size_t k = 0; k < work.size(); ++k) {
      BoneWork& w = work[k];
      const std::string body = w.bone->body;
      Stopwatch image_clock;
      const auto draw = [&](const BoneImageData& bone, SummaryImage image, const char* suffix) {
        const fs::path file = fs::path("images") / (body + "_" + suffix + ".png");
        renderImage(w, bone, c, image, options.image_size, study.label_muscles, out / file, &png_writer);
        result.render_timings.emplace_back(body + " " + suffix, image_clock.lap());
        return file;
      };
      // The chart first, while the display meshes are still being made.
      const std::optional<fs::path> chart =
          w.report.crossval ? std::optional(draw(imageDataOf(w, DisplayMeshes{}), SummaryImage::CrossValidation, "crossval"))
                            : std::nullopt;
      const DisplayMeshes meshes = c.display[k].get();
      result.render_timings.emplace_back(body + " display meshes (wait)", image_clock.lap());
      const BoneImageData bone = imageDataOf(w, meshes);
      w.report.images.emplace_back(fmt::format("{}: the specimen mapped onto the subject", body),
                                   draw(bone, SummaryImage::Overlay, "overlay"));
      w.report.images.emplace_back(fmt::format("{}: mapped muscle attachments", body),
                                   draw(bone, SummaryImage::Attachments, "attachments"));
      if (chart) w.report.images.emplace_back(fmt::format("{}: leave-one-out errors and predicted errors", body), *chart);
      if (w.subject.mesh) {
        w.report.viewer = detail::boneViewer(bone, scaled);
        result.render_timings.emplace_back(body + " 3D view", image_clock.lap());
      }
    }
    Stopwatch write_clock;
    png_writer.wait();
    result.render_timings.emplace_back("PNG files (wait)", write_clock.lap());
  }
  result.timings.emplace_back("render", clock.lap());

  StudyReport report;
  report.name = study.name;
  report.description = study.description;
  report.study_file = study.file.filename().string();
  for (const BoneWork& w : work) report.bones.push_back(w.report);
  report.atlas = &scaled;
  report.warnings = result.warnings;
  report.timings = result.timings;
  report.provenance = fmt::format("Made by osteoscale {} on {} ({}), by the command `{}`. run.json lists every input "
                                  "and output with its SHA-256.",
                                  version(), started, detail::hostSystem(),
                                  options.command.empty() ? std::string("(none recorded)") : fmt::format("{}", fmt::join(options.command, " ")));
  writeFileAtomically(out / "report.md", formatStudyMarkdown(report));
  writeFileAtomically(out / "report.html", formatStudyHtml(report, out));

  std::string summary = fmt::format("{}\n", study.name);
  for (const BoneWork& w : work) {
    const FitResult& f = w.report.fit;
    summary += fmt::format("  {}: s = {:.4f}, det R = {:+.0f}{}, RMS {:.2f} mm over {} landmarks", w.bone->body,
                           f.transform.scale, f.transform.determinant(), f.mirrored ? " (mirror)" : "", f.rms, f.usedLandmarks());
    if (w.models) summary += fmt::format("; model {}", modelKindName(w.models->choice().kind));
    if (w.report.crossval) {
      summary += fmt::format("; leave-one-out median {:.2f} mm, max {:.2f} mm", w.report.crossval->summary.distance.median,
                             w.report.crossval->summary.distance.max);
    }
    summary += "\n";
  }
  std::size_t mapped = 0;
  for (const ScaledMuscle& m : scaled.muscles) {
    for (const ScaledPoint& p : m.points) mapped += p.mapped ? 1 : 0;
  }
  summary += fmt::format("  atlas: {} muscles, {} points mapped\n", scaled.muscles.size(), mapped);
  for (const std::string& warning : result.warnings) summary += "  warning: " + warning + "\n";
  writeFileAtomically(out / "summary.txt", summary);
  result.timings.emplace_back("report", clock.lap());
  // Last: the marker that makes the folder osteoscale's, so that a later run may replace it.
  writeFileAtomically(out / detail::kRunMarker, formatJson(runRecord(study, options, inputs, out, started)));

  replaceFolder(out, destination);
  staging.release();
  // run.json's SHA-256 of every input and output, and the swap: after the report, so it
  // is the one stage the report cannot list.
  result.timings.emplace_back("record", clock.lap());
  result.output = destination;
  result.summary = summary;
  return result;
}

// "subject left tibia; atlas tibia_r, mirrored": the subject's bone by its side, the
// atlas body it came from, and whether the map mirrors. The bone's kind is the atlas
// body's name without its side tokens (r, l, right, left).
std::string boneTitle(const StudyBone& bone, bool mirrored) {
  std::string kind;
  for (std::size_t begin = 0; begin <= bone.body.size();) {
    const std::size_t end = std::min(bone.body.find_first_of("_.- ", begin), bone.body.size());
    const std::string token = bone.body.substr(begin, end - begin);
    std::string lower = token;
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char ch) { return std::tolower(ch); });
    if (!token.empty() && lower != "r" && lower != "l" && lower != "right" && lower != "left") {
      kind += (kind.empty() ? "" : " ") + token;
    }
    begin = end + 1;
  }
  const std::string& side = bone.subject.side;
  return fmt::format("subject {}{}; atlas {}{}", side.empty() ? "" : side + " ", kind.empty() ? bone.body : kind,
                     bone.body, mirrored ? ", mirrored" : "");
}


}  // namespace osteoscale
