// osteoscale run: load -> fit per bone -> cross-validation -> scaled atlas -> images ->
// report, staged in a sibling folder and moved into place at the end. The computing
// stages are in study_computation.cpp; here the study is written, drawn and reported.

#include "osteoscale/pipeline/pipeline.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/core/version.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/opensim/fitted_model.h"
#include "osteoscale/opensim/opensim.h"
#include "osteoscale/pipeline/provenance.h"
#include "osteoscale/report/crossval_report.h"
#include "osteoscale/report/opensim_report.h"
#include "osteoscale/report/report.h"
#include "osteoscale/report/study_report.h"
#include "osteoscale/report/viewer_scene.h"
#include "osteoscale/report/transfer_report.h"

#include "exports.h"
#include "folder_swap.h"
#include "study_computation.h"

#include <fmt/format.h>
#include <fmt/ranges.h>


#include <algorithm>
#include <cctype>
#include <ctime>
#include <map>
#include <mutex>
#include <set>

namespace osteoscale {

namespace fs = std::filesystem;
using detail::BoneRun;
using detail::StudyRun;

namespace {

std::string isoTimeNow() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

/// Text outputs, formatted in memory and then written together: path (relative to the
/// output folder) and bytes.
using OutputFiles = std::vector<std::pair<fs::path, std::string>>;

void writeOutputs(const fs::path& folder, const OutputFiles& files) {
  for (const auto& [path, text] : files) writeFileAtomically(folder / path, text);
}

/// fits/<bone>.json and .txt; crossval/<bone>.csv, .json and .md (the chosen model's
/// folds), and beside them every other model's folds as crossval/<bone>.<model>.*.
void formatBoneFiles(const BoneRun& b, OutputFiles& files) {
  const std::string& body = b.bone->body;
  files.emplace_back(fs::path("fits") / (body + ".json"), formatBoneFitJson(b.fit, b.request));
  files.emplace_back(fs::path("fits") / (body + ".txt"),
                     boneFitText(b.fit, formatFitSummary(b.fit.fit, b.request.provenance)));
  if (b.transfer) {
    // The subject's landmarks as the transfer placed them, which the fit then used.
    files.emplace_back(fs::path("fits") / (body + ".transfer.json"), landmarkTransferJson(*b.transfer));
    files.emplace_back(fs::path("fits") / (body + ".subject-landmarks.csv"),
                       formatLandmarksCsv(b.subject.landmarks, LengthUnit::Millimetre));
  }
  if (b.fit.models) {
    for (const ModelCandidate& candidate : b.fit.models->candidates) {
      if (!candidate.available || candidate.crossval.folds.empty()) continue;
      const std::string stem = body + "." + std::string(modelKindName(candidate.kind));
      files.emplace_back(fs::path("crossval") / (stem + ".json"), formatCrossValidationJson(candidate.crossval));
      files.emplace_back(fs::path("crossval") / (stem + ".csv"), formatCrossValidationCsv(candidate.crossval));
    }
  }
  if (b.fit.crossval) {
    const CrossValidationResult& crossval = *b.fit.crossval;
    files.emplace_back(fs::path("crossval") / (body + ".csv"), formatCrossValidationCsv(crossval));
    files.emplace_back(fs::path("crossval") / (body + ".json"), formatCrossValidationJson(crossval));
    files.emplace_back(fs::path("crossval") / (body + ".md"), formatCrossValidationMarkdown(crossval, body));
  }
}

/// model/scaled.osim, and beside it, in each fitted body's frame on the subject (metres,
/// as OpenSim reads .vtp): the subject's own bone, which the body shows first, and the
/// body's meshes mapped by its fit (docs/opensim.md, "Body frames on the subject").
void writeScaledModel(const OsimModel& model, const Study& study, const StudyRun& run, const fs::path& folder,
                      RunResult& result) {
  std::vector<Warning>& warnings = result.warnings;
  fs::create_directories(folder);
  std::map<std::string, BoneMapping> mappings;
  ScaledModelOptions options;
  options.side_labels = study.scaling.side_labels;
  options.subject_mass = study.subject_mass;
  for (const BoneRun& b : run.bones) {
    mappings[b.bone->body] = b.mapping;
    const SubjectBodyFrame frame = subjectBodyFrame(b.bone->body, b.mapping, options.side_labels);
    const auto inBodyFrame = [&](const Eigen::Matrix3Xd& subject) {
      Eigen::Matrix3Xd out(3, subject.cols());
      for (Eigen::Index i = 0; i < subject.cols(); ++i) out.col(i) = frame.toBody(subject.col(i));
      return out;
    };
    if (b.subject.mesh) {
      const std::string name = frame.body + "_subject.vtp";
      writeMesh(folder / name, mapMesh(*b.subject.mesh, inBodyFrame, false), LengthUnit::Metre);
      options.subject_geometry[b.bone->body] = name;
    }
    const OsimBody* body = model.body(b.bone->body);
    if (body == nullptr || body->geometry.empty()) continue;
    std::vector<std::pair<fs::path, TriangleMesh>> mapped;
    for (const OsimGeometry& geometry : body->geometry) {
      const fs::path found = findGeometryFile(study.atlas, geometry.file);
      if (found.empty()) break;
      const std::string name = fs::path(geometry.file).stem().string() + "_mapped.vtp";
      const PointModel& bone_model = b.mapping.model;
      mapped.emplace_back(name, mapMesh(readMesh(found),
                                        [&](const Eigen::Matrix3Xd& v) { return inBodyFrame(bone_model.apply(v)); },
                                        bone_model.mirrored()));
    }
    if (mapped.size() != body->geometry.size()) {
      warnings.emplace_back(
          WarningCode::OsimGeometryMissing,
          fmt::format("model: body '{}' keeps its own meshes, scaled, as not all of them were found", body->name));
      continue;
    }
    std::vector<std::string>& names = options.specimen_geometry[b.bone->body];
    for (const auto& [name, mesh] : mapped) {
      writeMesh(folder / name, mesh, LengthUnit::Metre);
      names.push_back(name.string());
    }
  }
  const ScaledModel scaled = scaleModel(model, mappings, options);
  writeFileAtomically(folder / "scaled.osim", scaled.text);
  // The other bodies' meshes, so that OpenSim shows the whole model. A fitted body's own
  // meshes were replaced by the mapped ones on the body it became (its counterpart under
  // a mirror), which keeps no mesh of its own.
  std::set<std::string> replaced;
  for (const auto& entry : options.specimen_geometry) {
    replaced.insert(subjectBodyFrame(entry.first, mappings.at(entry.first), options.side_labels).body);
  }
  const ModelGeometryCopies geometry = geometryBesideOutput(model, study.atlas, folder / "scaled.osim", replaced);
  writeModelOutputs({}, geometry);
  appendWarnings(warnings, geometry.warnings, "model");
  writeFileAtomically(folder / "changes.json", formatScaledModelJson(scaled));
  for (const std::string& note : scaled.notes) result.notes.push_back("model: " + note);
  appendWarnings(warnings, scaled.warnings, "model");
}

/// The write stage: each bone's fit and leave-one-out files, the scaled atlas, the
/// exports and, for an OpenSim atlas, the scaled model.
void writeStudyFiles(const Study& study, const StudyRun& run, const fs::path& out, RunResult& result) {
  for (const char* sub : {"fits", "crossval", "atlas", "images", "exports"}) fs::create_directories(out / sub);
  OutputFiles files;
  std::set<LengthUnit> subject_units;
  for (const BoneRun& b : run.bones) {
    formatBoneFiles(b, files);
    subject_units.insert(b.subject.landmarks.file_unit);
  }
  const LengthUnit atlas_unit = subject_units.size() == 1 ? *subject_units.begin() : LengthUnit::Millimetre;
  files.emplace_back(fs::path("atlas") / "scaled.csv", formatScaledAtlasCsv(*run.scaled, atlas_unit));
  files.emplace_back(fs::path("atlas") / "scaled.json", formatScaledAtlasJson(*run.scaled));
  writeOutputs(out, files);
  std::vector<detail::BoneExport> exports;
  for (const BoneRun& b : run.bones) {
    exports.push_back({b.bone->body, &b.specimen.landmarks, &b.subject.landmarks, &b.report.fit, &b.mapping.model,
                       b.report.crossval ? &*b.report.crossval : nullptr, b.specimen.mesh ? &*b.specimen.mesh : nullptr,
                       b.subject.landmarks.file_unit});
  }
  detail::writeExports(out / "exports", exports, *run.scaled);
  if (run.model) writeScaledModel(*run.model, study, run, out / "model", result);
  result.wrote_model = run.model.has_value();
}

/// @param bone  imageDataOf(b), computed once for all of the bone's images
/// @param writer  where the PNG is encoded and written (on another thread), or null: here
void renderImage(const BoneRun& b, const BoneImageData& bone, const StudyRun& run, SummaryImage image,
                 ImageSize size, const std::vector<std::string>& label_muscles, const fs::path& png,
                 ImageWriter* writer = nullptr) {
  switch (image) {
    case SummaryImage::Overlay: renderScene(overlayScene(bone), size, png, writer); return;
    case SummaryImage::Attachments:
      renderScene(attachmentScene(bone, *run.scaled, label_muscles), size, png, writer);
      return;
    case SummaryImage::CrossValidation:
      if (!b.report.crossval) throw InvalidArgumentError(fmt::format("{}: {}", b.bone->body, b.report.crossval_note));
      renderBarChart(crossValidationChart(bone), {size.width, size.height * 2 / 3}, png, writer);
      return;
  }
}

/// One bone's three images and its 3D view: the chart first, while its display meshes
/// are still being made on other cores.
void renderBoneImages(const Study& study, const RunOptions& options, StudyRun& run, std::size_t k,
                      const fs::path& out, ImageWriter& png_writer, RunResult& result) {
  BoneRun& b = run.bones[k];
  const std::string body = b.bone->body;
  StageTimer timer(result.render_timings, body + " crossval");
  const auto draw = [&](const BoneImageData& bone, SummaryImage image, const char* suffix) {
    const fs::path file = fs::path("images") / (body + "_" + suffix + ".png");
    renderImage(b, bone, run, image, options.image_size, study.label_muscles, out / file, &png_writer);
    return file;
  };
  const std::optional<fs::path> chart =
      b.report.crossval ? std::optional(draw(imageDataOf(b, detail::DisplayMeshes{}), SummaryImage::CrossValidation,
                                             "crossval"))
                        : std::nullopt;
  timer.next(body + " display meshes (wait)");
  const detail::DisplayMeshes meshes = run.display[k].get();
  const BoneImageData bone = imageDataOf(b, meshes);
  timer.next(body + " overlay");
  b.report.images.emplace_back(fmt::format("{}: the specimen mapped onto the subject", body),
                               draw(bone, SummaryImage::Overlay, "overlay"));
  timer.next(body + " attachments");
  b.report.images.emplace_back(fmt::format("{}: mapped muscle attachments", body),
                               draw(bone, SummaryImage::Attachments, "attachments"));
  if (chart) b.report.images.emplace_back(fmt::format("{}: leave-one-out errors and predicted errors", body), *chart);
  if (!b.subject.mesh) return;
  timer.next(body + " 3D view");
  b.report.viewer = detail::boneViewer(bone, *run.scaled);
}

/// The render stage: every bone's images, each PNG encoded and written on a thread of
/// its own while the next is drawn.
void renderStudyImages(const Study& study, const RunOptions& options, StudyRun& run, const fs::path& out,
                       RunResult& result) {
  ImageWriter png_writer;
  for (std::size_t k = 0; k < run.bones.size(); ++k) renderBoneImages(study, options, run, k, out, png_writer, result);
  StageTimer timer(result.render_timings, "PNG files (wait)");
  png_writer.wait();
}

/// The report stage: report.md, report.html and summary.txt.
std::string writeReport(const Study& study, const RunOptions& options, const StudyRun& run, const RunResult& result,
                        const std::string& started, const fs::path& out) {
  StudyReport report;
  report.name = study.name;
  report.description = study.description;
  report.study_file = study.file.filename().string();
  for (const BoneRun& b : run.bones) report.bones.push_back(b.report);
  report.atlas = &*run.scaled;
  report.warnings = result.warnings;
  report.notes = result.notes;
  report.timings = result.timings;
  report.provenance = fmt::format("Made by osteoscale {} on {} ({}), by the command `{}`. run.json lists every input "
                                  "and output with its SHA-256.",
                                  version(), started, detail::hostSystem(),
                                  options.command.empty() ? std::string("(none recorded)")
                                                          : fmt::format("{}", fmt::join(options.command, " ")));
  const std::string summary = formatStudySummary(report);
  writeOutputs(out, {{"report.md", formatStudyMarkdown(report)},
                     {"report.html", formatStudyHtml(report, out)},
                     {"summary.txt", summary}});
  return summary;
}

/// run.json: what made this folder (docs/outputs.md). Its "tool" key is the marker that
/// lets a later run replace the folder.
std::string runRecordJson(const Study& study, const RunOptions& options, const std::vector<fs::path>& inputs,
                          const fs::path& staged, const std::string& started, const RunResult& result) {
  RunRecord record;
  record.warnings = result.warnings;
  record.notes = result.notes;
  record.command = options.command;
  record.study = study.file.string();
  record.started = started;
  record.finished = isoTimeNow();
  record.host = detail::hostSystem();
  // Every file read and written, by its SHA-256, so that a figure can be traced back to
  // exactly the data that made it.
  std::error_code ec;
  for (const fs::path& input : inputs) {
    const auto bytes = fs::file_size(input, ec);
    record.inputs.push_back({input.string(), ec ? 0 : bytes, detail::sha256Hex(input)});
  }
  std::vector<std::string> outputs;
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(staged, ec)) {
    if (entry.is_regular_file(ec) && entry.path().filename().string()[0] != '.') {
      outputs.push_back(entry.path().lexically_relative(staged).string());
    }
  }
  std::sort(outputs.begin(), outputs.end());
  for (const std::string& output : outputs) record.outputs.push_back({output, std::nullopt, detail::sha256Hex(staged / output)});
  record.batch_json = options.batch_json;
  for (const StudyBone& bone : study.bones) {
    record.bones.push_back({bone.body, std::string(fitModeName(bone.fit.mode)),
                            std::string(reflectionModeName(bone.fit.reflection)),
                            std::string(mirrorPlaneName(bone.fit.mirror_plane)),
                            bone.refine_surface ? "surface" : "none",
                            bone.subject.transfer_landmarks ? "transferred" : "file"});
  }
  return formatRunRecordJson(record);
}

}  // namespace

void renderStudyImage(const Study& study, const std::string& body, SummaryImage image, ImageSize size,
                      const fs::path& png) {
  checkOutputsAreNotInputs({png}, studyInputs(study));
  StudyRun run;
  detail::computeStudy(study, run, false);
  const BoneRun& b = detail::boneOf(run, body);
  renderImage(b, imageDataOf(b, detail::displayMeshesOf(b)), run, image, size, study.label_muscles, png);
}

RunResult runStudy(const Study& study, const RunOptions& options) {
  const std::string started = isoTimeNow();
  RunResult result;
  std::optional<StageTimer> stage(std::in_place, result.timings, "prepare");  // the inputs listed, the folder checked
  const fs::path destination = detail::normalisedOutputFolder(options.output.value_or(study.output));
  const std::vector<fs::path> inputs = studyInputs(study);
  detail::checkOutputFolder(destination, inputs);
  stage.reset();
  // The display meshes are reduced on other threads from when they are loaded, while the
  // study is computed, its files written and its charts drawn, which do not need them.
  StudyRun run;
  detail::computeStudy(study, run, options.render);
  result.timings.insert(result.timings.end(), run.timings.begin(), run.timings.end());
  result.warnings = run.warnings;
  result.notes = run.notes;
  stage.emplace(result.timings, "write");  // from the staging folder to the model
  if (!destination.parent_path().empty()) fs::create_directories(destination.parent_path());
  detail::StagingFolder staging(destination);
  const fs::path out = staging.path();
  writeStudyFiles(study, run, out, result);
  // VTK's rendering and its text renderer keep global state: a batch running subjects on
  // several threads draws one study at a time. The wait for the other's drawing is a stage
  // of its own, so that the render stage is this study's drawing alone.
  stage->next("wait");
  static std::mutex render_mutex;
  std::unique_lock<std::mutex> one_at_a_time(render_mutex, std::defer_lock);
  if (options.render) one_at_a_time.lock();
  stage->next("render");
  if (options.render) renderStudyImages(study, options, run, out, result);
  stage->next("report");
  result.summary = writeReport(study, options, run, result, started, out);
  stage->next("record");
  // Last: the marker that makes the folder osteoscale's, so that a later run may replace it.
  writeFileAtomically(out / detail::kRunMarker, runRecordJson(study, options, inputs, out, started, result));
  replaceFolder(out, destination);
  staging.release();
  stage.reset();  // run.json's hashes and the swap: the one stage the report cannot list
  result.output = destination;
  return result;
}

// "subject left tibia; atlas tibia_r, mirrored": the subject's bone by its side, the
// atlas body it came from, and whether the map mirrors. The bone's kind is the atlas
// body's name without its side tokens (SideLabels).
std::string boneTitle(const StudyBone& bone, bool mirrored) {
  const std::string kind = SideLabels{}.withoutSideTokens(bone.body);
  const std::string& side = bone.subject.side;
  return fmt::format("subject {}{}; atlas {}{}", side.empty() ? "" : side + " ", kind.empty() ? bone.body : kind,
                     bone.body, mirrored ? ", mirrored" : "");
}

}  // namespace osteoscale
