#pragma once
/// @file crossval_report.h
/// Writers for leave-one-out results: JSON, CSV (one row per landmark), Markdown laid
/// out like Challis (1995) Table 1, and a text table for the terminal. Lengths in mm.

#include "osteoscale/crossval/crossval.h"

#include <string>

namespace osteoscale {

/// The leave-one-out JSON `crossval --json` writes: `{unit, mode, reflection, flag_factor,
/// flag_min_distance, flag_error_ratio, fle, fle_source, folds: [{name, measured,
/// predicted, error, distance, relative_difference, predicted_tre, predicted_error,
/// error_ratio, fold_rms, mirrored, flagged, degenerate, degenerate_reason}], summary:
/// {folds, degenerate_folds, flagged_folds, mean, median, max, rms}}`, where each
/// statistic holds distance, predicted_tre, relative_difference [x,y,z] and
/// absolute_error [x,y,z]. NaN is written as null.
std::string formatCrossValidationJson(const CrossValidationResult& result);

/// One row per landmark; empty fields where a fold is degenerate or a value undefined.
std::string formatCrossValidationCsv(const CrossValidationResult& result);

/// Table 1 layout (point; x, y, z absolute relative differences; a Mean row) with the
/// distance and predicted-TRE columns, then the median, max and RMS rows.
/// @param title  a heading line, e.g. the bone and the files.
std::string formatCrossValidationMarkdown(const CrossValidationResult& result, const std::string& title);

/// A fixed-width table for the terminal.
std::string formatCrossValidationSummary(const CrossValidationResult& result);

}  // namespace osteoscale
