// What `run` writes about itself: summary.txt, the lines it prints, and run.json, the
// record of what made the folder (docs/outputs.md).

#include "osteoscale/report/study_report.h"
#include "report/json_documents.h"

#include "osteoscale/core/version.h"

#include <fmt/format.h>

namespace osteoscale {

std::string formatStudySummary(const StudyReport& report) {
  std::string summary = fmt::format("{}\n", report.name);
  for (const BoneReport& bone : report.bones) {
    const FitResult& f = bone.fit;
    summary += fmt::format("  {}: s = {:.4f}, det R = {:+.0f}{}, RMS {:.2f} mm over {} landmarks", bone.body,
                           f.transform.scale, f.transform.determinant(), f.mirrored ? " (mirror)" : "", f.rms,
                           f.usedLandmarks());
    if (bone.models) summary += fmt::format("; model {}", modelKindName(bone.models->choice().kind));
    if (bone.crossval) {
      summary += fmt::format("; leave-one-out median {:.2f} mm, max {:.2f} mm", bone.crossval->summary.distance.median,
                             bone.crossval->summary.distance.max);
    }
    summary += "\n";
  }
  std::size_t mapped = 0;
  for (const ScaledMuscle& m : report.atlas->muscles) {
    for (const ScaledPoint& p : m.points) mapped += p.mapped ? 1 : 0;
  }
  summary += fmt::format("  atlas: {} muscles, {} points mapped\n", report.atlas->muscles.size(), mapped);
  for (const Warning& warning : report.warnings) summary += "  warning: " + warning.message + "\n";
  for (const std::string& note : report.notes) summary += "  note: " + note + "\n";
  return summary;
}

std::string formatRunRecordJson(const RunRecord& r) {
  nlohmann::json record;
  record["tool"] = "osteoscale";
  record["version"] = version();
  record["command"] = r.command;
  record["study"] = r.study;
  record["started"] = r.started;
  record["finished"] = r.finished;
  record["host"] = r.host;
  const auto files = [](const std::vector<RecordedFile>& list) {
    nlohmann::json out = nlohmann::json::array();
    for (const RecordedFile& file : list) {
      nlohmann::json entry = {{"path", file.path}, {"sha256", file.sha256}};
      if (file.bytes) entry["bytes"] = *file.bytes;
      out.push_back(entry);
    }
    return out;
  };
  record["inputs"] = files(r.inputs);
  record["outputs"] = files(r.outputs);
  // The batch record comes as text from the cohort module; parsed and written again it
  // reads as it was built (every number round-trips).
  if (!r.batch_json.empty()) record["batch"] = nlohmann::json::parse(r.batch_json);
  record["bones"] = nlohmann::json::object();
  for (const RecordedBone& bone : r.bones) {
    record["bones"][bone.body] = {
        {"mode", bone.mode},           {"reflection", bone.reflection},
        {"mirror_plane", bone.mirror_plane}, {"refine", bone.refine},
        {"subject_landmarks", bone.subject_landmarks}};
  }
  record["warnings"] = warningsToJson(r.warnings);
  record["notes"] = r.notes;
  return formatJson(record);
}

}  // namespace osteoscale
