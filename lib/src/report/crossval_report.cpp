#include "osteoscale/core/version.h"
#include "report/json_documents.h"

#include "json_numbers.h"
#include "table_cell.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace osteoscale {

namespace {

using report_detail::number;
using report_detail::vector3;

nlohmann::json statisticJson(const CrossValidationSummary& s, double FoldStatistics::*field) {
  nlohmann::json relative = nlohmann::json::array();
  nlohmann::json absolute = nlohmann::json::array();
  for (int k = 0; k < 3; ++k) {
    relative.push_back(number(s.relative_difference[k].*field));
    absolute.push_back(number(s.absolute_error[k].*field));
  }
  return {{"distance", number(s.distance.*field)},
          {"predicted_tre", number(s.predicted_tre.*field)},
          {"predicted_error", number(s.predicted_error.*field)},
          {"relative_difference", relative},
          {"absolute_error", absolute}};
}

using report_detail::tableCell;

std::string csvNumber(double value) { return std::isfinite(value) ? fmt::format("{:.9g}", value) : ""; }

std::string csvText(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

/// The flag rule in words, with its numbers (docs/math.md, "Flagged landmarks").
std::string flagRule(const CrossValidationResult& result) {
  const CrossValidationOptions& o = result.options;
  std::string rule = fmt::format("> {:.2f} × its predicted error", result.summary.flag_error_ratio);
  if (o.flag_factor > 0.0) rule += fmt::format(" or > {:g} × the median", o.flag_factor);
  return rule + fmt::format(", and > {:g} mm", o.flag_min_distance);
}

}  // namespace

nlohmann::json crossValidationToJson(const CrossValidationResult& result) {
  nlohmann::json folds = nlohmann::json::array();
  for (const CrossValidationFold& f : result.folds) {
    const bool ok = !f.degenerate;
    folds.push_back({{"name", f.name},
                     {"measured", vector3(f.measured)},
                     {"predicted", ok ? vector3(f.predicted) : nlohmann::json(nullptr)},
                     {"error", ok ? vector3(f.error) : nlohmann::json(nullptr)},
                     {"distance", ok ? number(f.distance) : nlohmann::json(nullptr)},
                     {"relative_difference", ok ? vector3(f.relative_difference) : nlohmann::json(nullptr)},
                     {"predicted_tre", ok ? number(f.predicted_tre) : nlohmann::json(nullptr)},
                     {"predicted_error", ok ? number(f.predicted_error) : nlohmann::json(nullptr)},
                     {"error_ratio", ok ? number(f.error_ratio) : nlohmann::json(nullptr)},
                     {"fold_rms", ok ? number(f.fold_rms) : nlohmann::json(nullptr)},
                     {"mirrored", f.mirrored},
                     {"flagged", f.flagged},
                     {"degenerate", f.degenerate},
                     {"degenerate_reason", f.degenerate ? nlohmann::json(f.degenerate_reason) : nlohmann::json(nullptr)}});
  }
  const CrossValidationSummary& s = result.summary;
  return {{"unit", "mm"},
          {"version", version()},
          {"mode", fitModeName(result.options.fit.mode)},
          {"reflection", reflectionModeName(result.options.fit.reflection)},
          {"flag_factor", number(result.options.flag_factor)},
          {"flag_min_distance", number(result.options.flag_min_distance)},
          {"flag_error_ratio", number(s.flag_error_ratio)},
          {"fle", number(result.fle)},
          {"fle_source", result.fle_source},
          {"folds", folds},
          {"summary",
           {{"folds", s.folds},
            {"degenerate_folds", s.degenerate_folds},
            {"flagged_folds", s.flagged_folds},
            {"mean", statisticJson(s, &FoldStatistics::mean)},
            {"median", statisticJson(s, &FoldStatistics::median)},
            {"max", statisticJson(s, &FoldStatistics::max)},
            {"rms", statisticJson(s, &FoldStatistics::rms)}}},
          {"warnings", warningsToJson(result.warnings)}};
}

std::string formatCrossValidationJson(const CrossValidationResult& result) {
  return formatJson(crossValidationToJson(result));
}

std::string formatCrossValidationCsv(const CrossValidationResult& result) {
  std::string out =
      "# leave-one-out cross-validation; lengths in mm\n"
      "name,measured_x,measured_y,measured_z,predicted_x,predicted_y,predicted_z,error_x,error_y,error_z,distance,"
      "relative_difference_x,relative_difference_y,relative_difference_z,predicted_tre,predicted_error,fold_rms,"
      "mirrored,flagged,degenerate\n";
  for (const CrossValidationFold& f : result.folds) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const auto value = [&](double v) { return csvNumber(f.degenerate ? nan : v); };
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", csvText(f.name),
                       csvNumber(f.measured.x()), csvNumber(f.measured.y()), csvNumber(f.measured.z()),
                       value(f.predicted.x()), value(f.predicted.y()), value(f.predicted.z()), value(f.error.x()),
                       value(f.error.y()), value(f.error.z()), value(f.distance), value(f.relative_difference.x()),
                       value(f.relative_difference.y()), value(f.relative_difference.z()), value(f.predicted_tre),
                       value(f.predicted_error), value(f.fold_rms), f.mirrored ? 1 : 0, f.flagged ? 1 : 0, f.degenerate ? 1 : 0);
  }
  return out;
}

std::string formatCrossValidationMarkdown(const CrossValidationResult& result, const std::string& title) {
  const CrossValidationSummary& s = result.summary;
  std::string out = fmt::format("## {}\n\n", title);
  out += fmt::format(
      "Leave-one-out cross-validation: each landmark is left out in turn and predicted by a {} fit "
      "(reflection {}) to the others. Lengths in mm.\n\n",
      fitModeName(result.options.fit.mode), reflectionModeName(result.options.fit.reflection));
  out += "| Point excluded/predicted | x | y | z | distance (mm) | predicted TRE (mm) | predicted error (mm) |\n";
  out += "|---|---:|---:|---:|---:|---:|---:|\n";
  int index = 1;
  for (const CrossValidationFold& f : result.folds) {
    std::string label = fmt::format("{} {}", index++, f.name);
    if (f.degenerate) {
      out += fmt::format("| {} | degenerate | | | | | |\n", label);
      continue;
    }
    if (f.flagged) label = fmt::format("**{}** (flagged)", label);
    out += fmt::format("| {} | {} | {} | {} | {} | {} | {} |\n", label, tableCell(f.relative_difference.x(), 3),
                       tableCell(f.relative_difference.y(), 3), tableCell(f.relative_difference.z(), 3), tableCell(f.distance, 2),
                       tableCell(f.predicted_tre, 2), tableCell(f.predicted_error, 2));
  }
  const auto row = [&](const char* name, double FoldStatistics::*field) {
    out += fmt::format("| {} | {} | {} | {} | {} | {} | {} |\n", name, tableCell(s.relative_difference[0].*field, 3),
                       tableCell(s.relative_difference[1].*field, 3), tableCell(s.relative_difference[2].*field, 3),
                       tableCell(s.distance.*field, 2), tableCell(s.predicted_tre.*field, 2), tableCell(s.predicted_error.*field, 2));
  };
  row("Mean", &FoldStatistics::mean);
  row("Median", &FoldStatistics::median);
  row("Max", &FoldStatistics::max);
  row("RMS", &FoldStatistics::rms);
  out += fmt::format(
      "\nx, y, z: absolute relative differences |(y − ŷ)/y| per axis, as in Challis (1995) Table 1; they depend on "
      "where the coordinate origin is, the distance does not. Flagged: distance {} (a set with no misplaced landmark "
      "shows a flag in 5 % of cases). ",
      flagRule(result));
  out += fmt::format("{} folds, {} degenerate, {} flagged.\n", s.folds, s.degenerate_folds, s.flagged_folds);
  out += fmt::format(
      "\nPredicted TRE: Fitzpatrick, West and Maurer's, with the FLE from the fold's own fit residual. Predicted error: "
      "what the fold's distance should be, RMS: FLE × √(1 + (TRE/FLE)²), with the FLE ({} mm, {}) measured from the "
      "other folds' distances; it covers mis-picks and shape differences as they show at landmarks (docs/math.md).\n",
      tableCell(result.fle, 2), result.fle_source);
  for (const CrossValidationFold& f : result.folds) {
    if (f.degenerate) out += fmt::format("\n- {}: degenerate fold: {}\n", f.name, f.degenerate_reason);
  }
  return out;
}

std::string formatCrossValidationSummary(const CrossValidationResult& result) {
  std::size_t width = 8;
  for (const CrossValidationFold& f : result.folds) width = std::max(width, f.name.size());
  std::string out = fmt::format("leave-one-out: {} fit, reflection {}, {} folds (lengths in mm)\n",
                                fitModeName(result.options.fit.mode),
                                reflectionModeName(result.options.fit.reflection), result.summary.folds);
  out += fmt::format("  {:<{}} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10}\n", "landmark", width, "rel x", "rel y",
                     "rel z", "distance", "pred. TRE", "pred. err");
  for (const CrossValidationFold& f : result.folds) {
    if (f.degenerate) {
      out += fmt::format("  {:<{}} degenerate: {}\n", f.name, width, f.degenerate_reason);
      continue;
    }
    out += fmt::format("  {:<{}} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10}{}\n", f.name, width,
                       tableCell(f.relative_difference.x(), 3), tableCell(f.relative_difference.y(), 3),
                       tableCell(f.relative_difference.z(), 3), tableCell(f.distance, 3), tableCell(f.predicted_tre, 3),
                       tableCell(f.predicted_error, 3), f.flagged ? "  FLAGGED: likely misplaced or mislabelled" : "");
  }
  const CrossValidationSummary& s = result.summary;
  out += fmt::format("  {:<{}} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10}\n", "mean", width,
                     tableCell(s.relative_difference[0].mean, 3), tableCell(s.relative_difference[1].mean, 3),
                     tableCell(s.relative_difference[2].mean, 3), tableCell(s.distance.mean, 3), tableCell(s.predicted_tre.mean, 3),
                     tableCell(s.predicted_error.mean, 3));
  out += fmt::format("  predicted error: FLE {} mm ({}) x sqrt(1 + (TRE/FLE)^2) (docs/math.md)\n", tableCell(result.fle, 3),
                     result.fle_source);
  out += fmt::format("  distance median {} mm, max {} mm, RMS {} mm; {} flagged (distance {}), {} degenerate\n",
                     tableCell(s.distance.median, 3), tableCell(s.distance.max, 3), tableCell(s.distance.rms, 3), s.flagged_folds,
                     flagRule(result), s.degenerate_folds);
  return out;
}

void addPredictionFle(nlohmann::json& fit_json, double fle, const std::string& source) {
  if (!fit_json.contains("error_model") || !fit_json["error_model"].is_object()) return;
  fit_json["error_model"]["prediction_fle"] = number(fle);
  fit_json["error_model"]["prediction_fle_source"] = source;
}

}  // namespace osteoscale
