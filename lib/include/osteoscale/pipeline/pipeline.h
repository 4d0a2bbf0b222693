#pragma once
/// @file pipeline.h
/// `osteoscale run`: a study from landmark files to the scaled atlas, with a fit,
/// cross-validation and summary images per bone, and a report. The output folder is
/// built beside its destination and moved into place only when complete, so a failed
/// run leaves no partial folder and an earlier result intact.

#include "osteoscale/core/warning.h"
#include "osteoscale/render/render.h"
#include "osteoscale/pipeline/study.h"


#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace osteoscale {

struct RunOptions {
  std::optional<std::filesystem::path> output;  ///< overrides the study's
  bool render = true;                           ///< draw the summary images
  ImageSize image_size{1600, 900};
  std::vector<std::string> command;  ///< the command line, recorded in run.json
  /// When `batch` runs the study: its template and manifest row, as JSON text, recorded
  /// in run.json as "batch" (docs/outputs.md); empty otherwise.
  std::string batch_json;
};

struct RunResult {
  std::filesystem::path output;
  std::string summary;                                   ///< what `run` prints
  std::vector<std::pair<std::string, double>> timings;   ///< stage, seconds
  /// Within the render stage: each image ("tibia_r overlay"), the wait for a bone's display
  /// meshes, and its 3D view, in seconds.
  std::vector<std::pair<std::string, double>> render_timings;
  std::vector<Warning> warnings;  ///< what may be wrong, and what to do
  std::vector<std::string> notes;     ///< what was done as asked that a user should know (a mirror, points kept unmapped)
  bool wrote_model = false;  ///< model/scaled.osim, for an OpenSim atlas
};

/// The summary images of a bone.
enum class SummaryImage {
  Overlay,          ///< subject mesh and landmarks, the mapped specimen over them, residuals
  Attachments,      ///< the mapped muscle origins, insertions and via points on the subject
  CrossValidation,  ///< leave-one-out errors as bars, predicted TRE beside them
};

/// Draws one summary image of bone @p body of @p study, computing what it needs in
/// memory and writing nothing else. @throws the errors of the stages it runs
void renderStudyImage(const Study& study, const std::string& body, SummaryImage image, ImageSize size,
                      const std::filesystem::path& png);

/// Runs @p study into its output folder, which must be new, empty, or an earlier result
/// of osteoscale's (it holds run.json): any other folder is refused, never deleted.
/// @throws the errors of every stage; nothing is written then.
RunResult runStudy(const Study& study, const RunOptions& options = {});

/// Replaces @p destination by the folder @p staged (a sibling), atomically where the file
/// system allows (renameat2 RENAME_EXCHANGE), then removes the old folder.
/// @throws IoError
void replaceFolder(const std::filesystem::path& staged, const std::filesystem::path& destination);

}  // namespace osteoscale
