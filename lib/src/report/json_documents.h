#pragma once
// The JSON documents of the report module as nlohmann::json values, for the library's own
// modules (pipeline) that add to a document before it is written, and for the
// tests. Private to the library and not installed: the public headers give each document
// as text (formatScaledAtlasJson(), formatCrossValidationJson(), ...), so that no public
// header includes nlohmann (docs/architecture.md, "Public headers").

#include "osteoscale/report/crossval_report.h"
#include "osteoscale/report/model_report.h"
#include "osteoscale/report/opensim_report.h"
#include "osteoscale/report/report.h"
#include "osteoscale/report/surface_report.h"

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>
#include <vector>

namespace osteoscale {

// Warnings (core/warning.h)

/// `[{code, severity, message}, ...]`, as every document gives its warnings
/// (docs/warnings.md).
nlohmann::json warningsToJson(const std::vector<Warning>& warnings);

/// The code of a warning read from a document written before warnings had codes.
inline constexpr std::string_view kUnclassifiedWarning = "unclassified";

/// The warnings of a document's `warnings` array, as warningsToJson() writes them; a plain
/// string (an older document's) is a medium warning of code kUnclassifiedWarning.
/// @throws ParseError naming @p origin when an entry is neither
std::vector<Warning> warningsFromJson(const nlohmann::json& warnings, const std::string& origin);

/// The warnings of a subject folder's fits/<bone>.json, for the cohort's pages: none when
/// the document has no valid `warnings` array, as for a fit file that does not parse, so
/// that one damaged subject folder does not stop a cohort summary.
std::vector<Warning> fitDocumentWarnings(const nlohmann::json& fit, const std::string& origin);

// The fit (report.h)

/// The fit as JSON: scale, rotation (row-major nested arrays), translation,
/// determinant, mode, reflection, reflection_corrected, mirror_plane (or null),
/// singular_values, rms, helical_angles_deg, landmarks [{name, weight, residual,
/// distance}], unmatched, inverse, handedness (or null), warnings, unit ("mm").
/// Non-finite numbers (a missing landmark without coordinates) are written as null.
nlohmann::json fitToJson(const FitResult& fit, const FitProvenance& provenance = {});

/// fitToJson() without its `landmarks` array, which formatFitJson() writes from the fit
/// as it formats: a fit of 10^6 landmarks then holds no DOM of 10^7 nodes.
nlohmann::json fitToJsonWithoutLandmarks(const FitResult& fit, const FitProvenance& provenance = {});

/// What a surface refinement adds to each of a fit JSON's landmarks (registration.h,
/// addSurfaceRefinement()): `surface_discrepancy`, mm (null when not finite), and
/// `inconsistent`, for the first discrepancy->size() landmarks; none when null.
struct LandmarkSurfaceFields {
  const std::vector<double>* discrepancy = nullptr;
  const std::vector<bool>* inconsistent = nullptr;  ///< as long as discrepancy
};

/// formatJson() of fitToJson(fit) with @p json's other members and @p surface's fields,
/// byte for byte, from @p json (fitToJsonWithoutLandmarks(), with whatever was added to
/// it) and @p fit's landmarks, formatted one at a time.
std::string formatFitJson(const nlohmann::json& json, const FitResult& fit, const LandmarkSurfaceFields& surface = {});

/// The transform of a fit JSON written by fitToJson() (`osteoscale fit --json`):
/// scale, rotation and translation, in mm.
/// @throws ParseError naming the file and the missing or malformed field, when the
///         rotation is not orthogonal, or when the file's unit is not mm.
SimilarityTransform transformFromFitJson(const nlohmann::json& fit, const std::string& origin);

/// Adds the map's surface error model (map_error.h) to a fit JSON's error_model, as
/// `surface`, so that `scale` predicts from a fit file what `run` predicts.
void addSurfaceErrorModel(nlohmann::json& fit_json, const SurfaceErrorModel& model);

/// The scaled atlas as JSON: `points` [{muscle, role, body, specimen, subject (null
/// unless mapped), frame, predicted_tre, mapped}], `muscles` [{muscle, subject_name, specimen_length,
/// subject_length, length_change}], `warnings`, `unit` ("mm").
nlohmann::json scaledAtlasToJson(const ScaledAtlas& atlas);

/// @p json as indented text with a final newline. Text that is not valid UTF-8 (a file
/// path, say) is written with replacement characters rather than failing the output.
std::string formatJson(const nlohmann::json& json);

// Leave-one-out (crossval_report.h)

/// `{unit, mode, reflection, flag_factor, flag_min_distance, flag_error_ratio, fle,
/// fle_source, folds: [{name, measured, predicted, error, distance, relative_difference,
/// predicted_tre, predicted_error, error_ratio, fold_rms, mirrored, flagged, degenerate,
/// degenerate_reason}], summary: {folds, degenerate_folds, flagged_folds,
/// mean, median, max, rms}, warnings}`, where each statistic holds distance, predicted_tre,
/// relative_difference [x,y,z] and absolute_error [x,y,z]. NaN is written as null.
nlohmann::json crossValidationToJson(const CrossValidationResult& result);

/// Adds to a fit's JSON (fitToJson()) the FLE that predicted errors use and where it came
/// from: error_model.prediction_fle (mm) and error_model.prediction_fle_source
/// ("leave-one-out" or "given"), which readBoneMapping() reads back.
void addPredictionFle(nlohmann::json& fit_json, double fle, const std::string& source);

// Surface refinement (surface_report.h)

/// {mean, rms, p95, max} of a distance, as the fit JSON's `surface` entries give it.
nlohmann::json surfaceDistanceJson(const SurfaceDistance& distance);

/// Adds the refinement to a fit's JSON (fitToJson() of refinement.fit): `surface`
/// {before, after: {mean, rms, p95, max}, iterations, converged, inlier_fraction,
/// proper_mean, mirror_mean (Allow mode), landmark_fit: {scale, rms}}, and to every entry
/// of `landmarks` its `surface_discrepancy` (mm) and `inconsistent`.
void addSurfaceRefinement(nlohmann::json& fit_json, const SurfaceRefinement& refinement);

// Models (model_report.h)

/// Adds to a fit's JSON: `model` (the chosen one's name), `models` [{model, loo_median,
/// loo_max, loo_mean, chosen, available, reason}], `model_rule`, and the chosen model's
/// parameters: `affine` {matrix 3 x 4} or `tps` {centres, coefficients, affine, lambda,
/// driven_by}; and its leave-one-out FLE as `error_model.prediction_fle`.
void addModelSelection(nlohmann::json& fit_json, const ModelSelection& selection);

/// The model a fit JSON names (`model`; absent means similarity), with @p similarity
/// from its transform. @throws ParseError naming @p origin and the key.
PointModel pointModelFromFitJson(const nlohmann::json& fit, const SimilarityTransform& similarity,
                                 const std::string& origin);

// OpenSim (opensim_report.h)

/// {"model": FILE, "pose": "default", "muscles": [{"muscle", "length" (m, null when it
/// cannot be computed), "active_points", "wraps", "wrapped" (those it wraps over in the
/// pose), "unsupported"}]}
nlohmann::json musculotendonLengthsJson(const PoseMeasurement& measured, const std::string& model);

/// {"muscles": [{"muscle", "length_before", "length_after", "ratio", "scaled",
/// "optimal_fiber_length": [before, after], "tendon_slack_length": [before, after]}],
/// "bodies": [{"body", "mass": [before, after]}], "model_mass": [before, after],
/// "warnings": [...]}
nlohmann::json scaledMechanicsJson(const ScaledMechanics& scaled);

/// A fitted model's changes (model/changes.json): {"frames": [{"atlas_body", "body",
/// "mirrored", "similarity", "scale", "origin" (mm, subject), "axes" (rows)}], "joints":
/// [{"joint", "parent", "child", "from_parent", "from_child" (mm), "distance", "bound"}],
/// then scaledMechanicsJson()'s keys.
nlohmann::json scaledModelJson(const ScaledModel& scaled);

}  // namespace osteoscale
