#include "osteoscale/core/warning.h"

#include <algorithm>

#include "osteoscale/core/error.h"

namespace osteoscale {

namespace {

struct WarningKind {
  std::string_view code;
  Severity severity;
};

/// Each code's name and severity; docs/warnings.md gives the meaning and the fix, and
/// tests/core_test.cpp holds the two to each other.
WarningKind kindOf(WarningCode code) noexcept {
  switch (code) {
    case WarningCode::MeshSizeImplausible: return {"mesh.size_implausible", Severity::High};
    case WarningCode::MeshCoincidentCorners: return {"mesh.coincident_corners", Severity::Low};
    case WarningCode::MeshDuplicateFaces: return {"mesh.duplicate_faces", Severity::Low};
    case WarningCode::MeshNonManifoldEdges: return {"mesh.non_manifold_edges", Severity::Low};
    case WarningCode::MeshZeroAreaFaces: return {"mesh.zero_area_faces", Severity::Low};
    case WarningCode::PointsOffMesh: return {"points.off_mesh", Severity::High};
    case WarningCode::LandmarkOffSurface: return {"landmarks.off_surface", Severity::Medium};
    case WarningCode::LandmarkUnitsDiffer: return {"landmarks.units_differ", Severity::High};
    case WarningCode::LandmarksOneSideOnly: return {"landmarks.one_side_only", Severity::Medium};
    case WarningCode::FitReflectionCorrected: return {"fit.reflection_corrected", Severity::High};
    case WarningCode::FitHandednessWeak: return {"fit.handedness_weak", Severity::Medium};
    case WarningCode::FitScaleImplausible: return {"fit.scale_implausible", Severity::High};
    case WarningCode::FitMirrorUnasked: return {"fit.mirror_unasked", Severity::Medium};
    case WarningCode::FitSidesDisagree: return {"fit.sides_disagree", Severity::High};
    case WarningCode::RefinementCandidateDropped: return {"refinement.candidate_dropped", Severity::Low};
    case WarningCode::RefinementLandmarkInconsistent: return {"refinement.landmark_inconsistent", Severity::Medium};
    case WarningCode::RefinementNoGain: return {"refinement.no_gain", Severity::Medium};
    case WarningCode::AlignmentNotDecisive: return {"alignment.not_decisive", Severity::Medium};
    case WarningCode::AlignmentLooseOverlap: return {"alignment.loose_overlap", Severity::High};
    case WarningCode::CrossvalLandmarkFlagged: return {"crossval.landmark_flagged", Severity::Medium};
    case WarningCode::CrossvalFoldDegenerate: return {"crossval.fold_degenerate", Severity::Medium};
    case WarningCode::ModelMirrorDisagrees: return {"model.mirror_disagrees", Severity::High};
    case WarningCode::AtlasPointsSpread: return {"atlas.points_spread", Severity::High};
    case WarningCode::AtlasPointsOffSubject: return {"atlas.points_off_subject", Severity::High};
    case WarningCode::AtlasNamesRepeated: return {"atlas.names_repeated", Severity::Medium};
    case WarningCode::AtlasMuscleMixedMirror: return {"atlas.muscle_mixed_mirror", Severity::Low};
    case WarningCode::AtlasCounterpartMissing: return {"atlas.counterpart_missing", Severity::Low};
    case WarningCode::AtlasBoneUnfitted: return {"atlas.bone_unfitted", Severity::Medium};
    case WarningCode::OsimWrapSizeUnscaled: return {"osim.wrap_size_unscaled", Severity::Medium};
    case WarningCode::OsimMuscleUnscaled: return {"osim.muscle_unscaled", Severity::High};
    case WarningCode::OsimJointCentresApart: return {"osim.joint_centres_apart", Severity::High};
    case WarningCode::OsimGeometryMissing: return {"osim.geometry_missing", Severity::Low};
    case WarningCode::ImagesUnknownLabel: return {"images.unknown_label", Severity::Low};
  }
  return {"unknown", Severity::Medium};
}

}  // namespace

std::string_view severityName(Severity severity) noexcept {
  switch (severity) {
    case Severity::High: return "high";
    case Severity::Medium: return "medium";
    case Severity::Low: return "low";
  }
  return "medium";
}

Severity parseSeverity(std::string_view name) {
  for (Severity s : {Severity::High, Severity::Medium, Severity::Low}) {
    if (name == severityName(s)) return s;
  }
  throw InvalidArgumentError("unknown warning severity '" + std::string(name) + "': expected high, medium or low");
}

std::string_view warningCode(WarningCode code) noexcept { return kindOf(code).code; }

Severity warningSeverity(WarningCode code) noexcept { return kindOf(code).severity; }

Warning::Warning(WarningCode kind, std::string text)
    : code(warningCode(kind)), severity(warningSeverity(kind)), message(std::move(text)) {}

Warning prefixed(const std::string& where, Warning warning) {
  if (!where.empty()) warning.message = where + ": " + warning.message;
  return warning;
}

void appendWarnings(std::vector<Warning>& warnings, const std::vector<Warning>& more, const std::string& where) {
  for (const Warning& w : more) warnings.push_back(prefixed(where, w));
}

std::vector<std::string> messagesOf(const std::vector<Warning>& warnings) {
  std::vector<std::string> messages;
  for (const Warning& w : warnings) messages.push_back(w.message);
  return messages;
}

std::vector<std::string> warningLines(const std::vector<Warning>& warnings) {
  std::vector<std::string> lines;
  for (const Warning& w : warnings) lines.push_back("[" + std::string(severityName(w.severity)) + "] " + w.code + ": " + w.message);
  return lines;
}

std::vector<Warning> bySeverity(std::vector<Warning> warnings) {
  std::stable_sort(warnings.begin(), warnings.end(),
                   [](const Warning& a, const Warning& b) { return a.severity < b.severity; });
  return warnings;
}

bool hasWarning(const std::vector<Warning>& warnings, WarningCode code) {
  return std::any_of(warnings.begin(), warnings.end(), [&](const Warning& w) { return w.code == warningCode(code); });
}

}  // namespace osteoscale
