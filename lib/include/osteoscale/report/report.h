#pragma once
/// @file report.h
/// Writers for fit results: JSON (for other tools and for `osteoscale scale`) and a
/// readable text summary. Every number is in millimetres and the outputs say so.

#include "osteoscale/fit/fit.h"
#include "osteoscale/scaling/scaling.h"

#include <map>
#include <string>
#include <string_view>

namespace osteoscale {

/// Where a fit's landmarks came from, for the record in its outputs.
struct FitProvenance {
  std::string source_file;
  std::string target_file;
};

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

/// readPointModel() of fit JSON text, as if read from @p origin. @throws ParseError
PointModel parsePointModel(std::string_view text, const std::string& origin);

/// The fit as the JSON `fit --json` writes, for a fit of landmarks alone: scale, rotation
/// (row-major nested arrays), translation, determinant, mode, reflection,
/// reflection_corrected, mirror_plane (or null), singular_values, rms, helical_angles_deg,
/// landmarks [{name, weight, residual, distance}], unmatched, inverse, handedness (or
/// null), warnings, unit ("mm"). Non-finite numbers are written as null.
std::string formatFitJson(const FitResult& fit, const FitProvenance& provenance = {});

/// The scaled atlas as CSV, one row per muscle: per point (origin, insertion, via<k>) its
/// coordinates in @p unit, its body and its frame (ScaledPoint::frame(): subject, atlas
/// <body>, or omitted, whose coordinates are empty), names relabelled where a bone
/// mirrors, then the input's further columns. It reads again as an atlas table.
std::string formatScaledAtlasCsv(const ScaledAtlas& atlas, LengthUnit unit);

/// The scaled atlas as the JSON `scale --json` writes: `points` [{muscle, role, body,
/// specimen, subject (null unless mapped), frame, predicted_tre, mapped}], `muscles`
/// [{muscle, subject_name, specimen_length, subject_length, length_change}], `warnings`,
/// `unit` ("mm").
std::string formatScaledAtlasJson(const ScaledAtlas& atlas);

/// What `scale` prints: the muscles and points mapped from @p atlas, and each bone's fit
/// (its scale and handedness, or its model), one line each.
std::string formatScalingSummary(const ScaledAtlas& scaled, const std::map<std::string, BoneMapping>& bones,
                                 const std::string& atlas);

/// A readable multi-line summary of the fit.
std::string formatFitSummary(const FitResult& fit, const FitProvenance& provenance = {});

}  // namespace osteoscale
