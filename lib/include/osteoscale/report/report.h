#pragma once
/// @file report.h
/// Writers for fit results: JSON (for other tools and for `osteoscale scale`) and a
/// readable text summary. Every number is in millimetres and the outputs say so.

#include "osteoscale/fit/fit.h"
#include "osteoscale/scaling/scaling.h"

#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <string_view>

namespace osteoscale {

/// Where a fit's landmarks came from, for the record in its outputs.
struct FitProvenance {
  std::string source_file;
  std::string target_file;
};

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

/// Reads a fit JSON file; see transformFromFitJson(). @throws IoError, ParseError
SimilarityTransform readFitJson(const std::string& path);

/// The model a fit JSON names (`model`: similarity when absent, affine, tps,
/// tps-surface), for `mesh transform` and `landmarks transform`. @throws IoError, ParseError
PointModel readPointModel(const std::string& path);

/// The mapping of one bone from a fit JSON: its transform and its `error_model`
/// (landmark configuration and FLE), for predicted TRE. @throws IoError, ParseError
BoneMapping readBoneMapping(const std::string& path);

/// readBoneMapping() of fit JSON text, as if read from @p origin. @throws ParseError
BoneMapping parseBoneMapping(std::string_view text, const std::string& origin);

/// Adds the map's surface error model (map_error.h) to a fit JSON's error_model, as
/// `surface`, so that `scale` predicts from a fit file what `run` predicts.
void addSurfaceErrorModel(nlohmann::json& fit_json, const SurfaceErrorModel& model);

/// The scaled atlas as CSV, one row per muscle: per point (origin, insertion, via<k>) its
/// coordinates in @p unit, its body and its frame (ScaledPoint::frame(): subject, atlas
/// <body>, or omitted, whose coordinates are empty), names relabelled where a bone
/// mirrors, then the input's further columns. It reads again as an atlas table.
std::string formatScaledAtlasCsv(const ScaledAtlas& atlas, LengthUnit unit);

/// The scaled atlas as JSON: `points` [{muscle, role, body, specimen, subject (null
/// unless mapped), frame, predicted_tre, mapped}], `muscles` [{muscle, subject_name, specimen_length,
/// subject_length, length_change}], `warnings`, `unit` ("mm").
nlohmann::json scaledAtlasToJson(const ScaledAtlas& atlas);

/// What `scale` prints: the muscles and points mapped from @p atlas, and each bone's fit
/// (its scale and handedness, or its model), one line each.
std::string formatScalingSummary(const ScaledAtlas& scaled, const std::map<std::string, BoneMapping>& bones,
                                 const std::string& atlas);

/// @p json as indented text with a final newline. Text that is not valid UTF-8 (a file
/// path, say) is written with replacement characters rather than failing the output.
std::string formatJson(const nlohmann::json& json);

/// A readable multi-line summary of the fit.
std::string formatFitSummary(const FitResult& fit, const FitProvenance& provenance = {});

}  // namespace osteoscale
