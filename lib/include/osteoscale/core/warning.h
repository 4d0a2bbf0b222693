#pragma once
/// @file warning.h
/// Warnings as data: every warning osteoscale gives has a stable code, a severity and a
/// message that names the likely cause and the fix. docs/warnings.md lists the codes.

#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace osteoscale {

/// How much a warning matters to the result (docs/warnings.md, "Severities").
enum class Severity {
  High,    ///< the result is likely wrong until the input is fixed
  Medium,  ///< the result may be affected: check what the warning names
  Low,     ///< changes no result: a defect or an omission worth knowing
};

/// "high", "medium" or "low", as JSON and Python give it.
std::string_view severityName(Severity severity) noexcept;

/// Parses severityName()'s names. @throws InvalidArgumentError listing them
Severity parseSeverity(std::string_view name);

/// Every kind of warning osteoscale gives. Each has one code and one severity
/// (warningCode(), warningSeverity()); docs/warnings.md says what each means and how to
/// act on it.
enum class WarningCode {
  MeshSizeImplausible,
  MeshCoincidentCorners,
  MeshDuplicateFaces,
  MeshNonManifoldEdges,
  MeshZeroAreaFaces,
  PointsOffMesh,
  LandmarkOffSurface,
  LandmarkUnitsDiffer,
  LandmarksOneSideOnly,
  FitReflectionCorrected,
  FitHandednessWeak,
  FitScaleImplausible,
  FitMirrorUnasked,
  FitSidesDisagree,
  RefinementCandidateDropped,
  RefinementLandmarkInconsistent,
  RefinementNoGain,
  AlignmentNotDecisive,
  AlignmentLooseOverlap,
  CrossvalLandmarkFlagged,
  CrossvalFoldDegenerate,
  ModelMirrorDisagrees,
  AtlasPointsSpread,
  AtlasPointsOffSubject,
  AtlasNamesRepeated,
  AtlasMuscleMixedMirror,
  AtlasCounterpartMissing,
  AtlasBoneUnfitted,
  OsimWrapSizeUnscaled,
  OsimMuscleUnscaled,
  OsimJointCentresApart,
  OsimGeometryMissing,
  ImagesUnknownLabel,
};

/// One past the last WarningCode, to walk them all.
inline constexpr int kWarningCodeCount = static_cast<int>(WarningCode::ImagesUnknownLabel) + 1;

/// The stable, dotted name of @p code, such as "fit.handedness_weak".
std::string_view warningCode(WarningCode code) noexcept;

/// The severity every warning of @p code has.
Severity warningSeverity(WarningCode code) noexcept;

/// A warning: input that is legal but suspicious, or a result to check.
struct Warning {
  std::string code;  ///< warningCode()'s name
  Severity severity = Severity::Medium;
  std::string message;  ///< a full sentence: what may be wrong, and what to do

  Warning() = default;
  Warning(WarningCode kind, std::string text);
  Warning(std::string code_name, Severity level, std::string text)
      : code(std::move(code_name)), severity(level), message(std::move(text)) {}

  bool operator==(const Warning& other) const {
    return code == other.code && severity == other.severity && message == other.message;
  }
};

/// @p warning with its message prefixed by where it arose ("tibia_r: ...").
Warning prefixed(const std::string& where, Warning warning);

/// Appends @p more to @p warnings, each message prefixed by @p where when it is not empty.
void appendWarnings(std::vector<Warning>& warnings, const std::vector<Warning>& more, const std::string& where = {});

/// The messages alone, in order.
std::vector<std::string> messagesOf(const std::vector<Warning>& warnings);

/// Each as one line, "[high] fit.scale_implausible: the scale s = ...", in order.
std::vector<std::string> warningLines(const std::vector<Warning>& warnings);

/// The warnings ordered high, medium, low, each severity in its own order.
std::vector<Warning> bySeverity(std::vector<Warning> warnings);

/// Whether any of @p warnings has @p code.
bool hasWarning(const std::vector<Warning>& warnings, WarningCode code);

}  // namespace osteoscale
