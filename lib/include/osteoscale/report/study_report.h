#pragma once
/// @file study_report.h
/// The report of a study run (`osteoscale run`): what it shows per bone, as Markdown and
/// as one self-contained HTML page.

#include "osteoscale/core/warning.h"
#include "osteoscale/report/report.h"
#include "osteoscale/crossval/crossval.h"
#include "osteoscale/models/models.h"

#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

namespace osteoscale {

/// A bone's interactive 3D view in report.html (docs/report-viewer.md).
struct BoneViewer {
  /// As the images' titles name the bone: "subject left tibia; atlas tibia_r, mirrored".
  std::string title;
  /// Binary glTF 2.0: the nodes "subject" and "mapped_specimen", in the subject's frame, in
  /// metres as glTF requires (the viewer scales it to mm).
  std::string glb;
  /// The rest of the scene, in the same frame, as JSON text: `landmarks` [{name, subject,
  /// mapped, residual_mm}], `attachments` [{muscle, role, position, predicted_error_mm}],
  /// `toward_camera` and `up` (the first view of the images), `marker_radius_mm`.
  std::string scene_json;
};

/// One bone of a study, for its report.
struct BoneReport {
  std::string body;
  FitResult fit;
  FitProvenance provenance;
  std::optional<CrossValidationResult> crossval;  ///< the chosen model's
  std::string crossval_note;  ///< why there is no cross-validation, when there is none
  /// When the study asks for another model than the similarity, or auto: every model's
  /// leave-one-out and the choice (models.h).
  std::optional<ModelSelection> models;
  /// refine = "surface": the two surfaces' mean distance before and after the refinement, mm.
  std::optional<std::pair<double, double>> surface_mean;
  /// The median error of the map at the bone's attachments, mm (docs/math.md), and what
  /// measured it ("surfaces", "landmarks"); NaN when nothing is known.
  double attachment_error = std::numeric_limits<double>::quiet_NaN();
  std::string attachment_error_source;
  /// refine = "surface": the same median under the landmark fit the refinement started from.
  std::optional<double> attachment_error_before_refinement;
  /// Captions and image files, relative to the report's folder.
  std::vector<std::pair<std::string, std::filesystem::path>> images;
  std::optional<BoneViewer> viewer;
};

/// Everything a study report shows.
struct StudyReport {
  std::string name;
  std::string description;
  std::string study_file;
  std::vector<BoneReport> bones;
  const ScaledAtlas* atlas = nullptr;
  std::vector<Warning> warnings;  ///< what may be wrong, and what to do
  std::vector<std::string> notes;     ///< what was done as asked that a user should know
  std::vector<std::pair<std::string, double>> timings;  ///< stage, seconds
  /// The footer: which version made the report, when, and by what command (run.json has
  /// the rest: every input and output by its SHA-256).
  std::string provenance;
};

/// summary.txt, what `run` prints: per bone its scale, handedness, RMS, model and
/// leave-one-out median and max; the atlas's muscles and mapped points; the warnings.
std::string formatStudySummary(const StudyReport& report);

/// One file that run.json records: its path, its size (inputs only) and its SHA-256.
struct RecordedFile {
  std::string path;
  std::optional<std::uintmax_t> bytes;
  std::string sha256;
};

/// How run.json records one bone's fit options.
struct RecordedBone {
  std::string body, mode, reflection, mirror_plane, refine;
  std::string subject_landmarks;  ///< "file", or "transferred" (landmarks = "transfer")
};

/// What made an output folder (docs/outputs.md, "run.json").
struct RunRecord {
  std::vector<std::string> command;
  std::string study, started, finished, host;
  std::vector<RecordedFile> inputs, outputs;
  /// When `batch` ran it: its template and manifest row, as JSON text; else empty.
  std::string batch_json;
  std::vector<RecordedBone> bones;
  std::vector<Warning> warnings;   ///< the run's, as summary.txt lists them
  std::vector<std::string> notes;  ///< what was done as asked
};

/// run.json, with the version that wrote it; its "tool" key is the marker that lets a
/// later run replace the folder.
std::string formatRunRecordJson(const RunRecord& record);

/// The report as Markdown; images are linked by their relative paths.
std::string formatStudyMarkdown(const StudyReport& report);

/// @p text with &, <, > and " as HTML entities, for any page osteoscale writes.
std::string escapeHtml(const std::string& text);

/// The report as one self-contained HTML file: images from @p folder are embedded as
/// base64 data. @throws IoError when an image cannot be read
std::string formatStudyHtml(const StudyReport& report, const std::filesystem::path& folder);

}  // namespace osteoscale
