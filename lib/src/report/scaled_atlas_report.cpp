#include "osteoscale/core/version.h"
#include "report/json_documents.h"

#include "json_numbers.h"

#include "osteoscale/core/text_fields.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <set>

namespace osteoscale {

using report_detail::number;
using report_detail::vector3;

std::string formatScaledAtlasCsv(const ScaledAtlas& atlas, LengthUnit unit) {
  const double per_mm = 1.0 / millimetresPer(unit);
  const std::size_t vias = atlas.atlas.via_points;
  std::string out = fmt::format(
      "# unit: {}\n# scaled by osteoscale: each point mapped with the fit of its own bone; <point>_frame says where "
      "its coordinates are: subject, atlas <body> (no fit for that bone; kept as the atlas has it), or omitted\n",
      unitName(unit));
  std::vector<std::string> roles{"origin", "insertion"};
  for (std::size_t k = 1; k <= vias; ++k) roles.push_back(fmt::format("via{}", k));
  std::vector<std::string> header{"muscle"};
  for (const std::string& role : roles) {
    // The first two groups keep the gait2392 table's names: body, origin_*, insertion_*, insertion_body.
    const std::string body = role == "origin" ? "body" : role + "_body";
    for (const std::string& column : {role + "_x", role + "_y", role + "_z", body, role + "_frame"}) header.push_back(column);
  }
  for (const std::string& column : atlas.atlas.extra_columns) header.push_back(column);
  std::vector<std::string> quoted;
  for (const std::string& h : header) quoted.push_back(text::quoteIfNeeded(h));
  out += fmt::format("{}\n", fmt::join(quoted, ","));
  const auto coordinate = [&](double value) { return fmt::format("{:.9g}", value * per_mm); };
  for (const ScaledMuscle& muscle : atlas.muscles) {
    std::vector<std::string> row{muscle.subject_name};
    for (const std::string& role : roles) {
      const ScaledPoint* point = role == "origin"      ? &muscle.points.front()
                                 : role == "insertion" ? &muscle.points.back()
                                                       : nullptr;
      for (const ScaledPoint& p : muscle.points) {
        if (point == nullptr && p.role == role) point = &p;
      }
      const bool coordinates = point != nullptr && !point->omitted;
      for (int c = 0; c < 3; ++c) row.push_back(coordinates ? coordinate(point->subject(c)) : std::string());
      row.push_back(point ? point->subject_body : std::string());
      row.push_back(point ? point->frame() : std::string());
    }
    for (const std::string& value : muscle.extra_values) row.push_back(value);
    for (std::string& value : row) value = text::quoteIfNeeded(value);
    out += fmt::format("{}\n", fmt::join(row, ","));
  }
  return out;
}

nlohmann::json scaledAtlasToJson(const ScaledAtlas& atlas) {
  nlohmann::json points = nlohmann::json::array();
  nlohmann::json muscles = nlohmann::json::array();
  for (const ScaledMuscle& muscle : atlas.muscles) {
    for (const ScaledPoint& p : muscle.points) {
      points.push_back({{"muscle", muscle.subject_name},
                        {"specimen_muscle", muscle.specimen_name},
                        {"role", p.role},
                        {"body", p.subject_body},
                        {"specimen_body", p.specimen_body},
                        {"specimen", vector3(p.specimen)},
                        {"subject", p.mapped ? vector3(p.subject) : nlohmann::json(nullptr)},
                        {"frame", p.frame()},
                        {"predicted_tre", number(p.predicted_tre)},
                        {"predicted_error", number(p.predicted_error)},
                        {"map_error", number(p.map_error)},
                        {"map_error_source", p.mapped ? nlohmann::json(p.map_error_source) : nlohmann::json(nullptr)},
                        {"attachment_sd", number(p.attachment_sd)},
                        {"error_extrapolated", p.error_extrapolated},
                        {"mapped", p.mapped}});
    }
    const double change = muscle.subject_length - muscle.specimen_length;
    nlohmann::json entry = {{"muscle", muscle.subject_name},
                            {"specimen_muscle", muscle.specimen_name},
                            {"mapped", muscle.mapped},
                            {"specimen_length", number(muscle.specimen_length)},
                            {"subject_length", number(muscle.subject_length)},
                            {"length_change", number(change)},
                            {"length_ratio", number(muscle.subject_length / muscle.specimen_length)}};
    if (!std::isfinite(change)) {
      entry["length_note"] = muscle.points.front().specimen_body != muscle.points.back().specimen_body
                                 ? "origin and insertion lie on different bones: their distance depends on the joint "
                                   "posture, which bone-local atlas coordinates do not fix"
                                 : "not every point was mapped";
    }
    muscles.push_back(entry);
  }
  return {{"unit", "mm"}, {"version", version()}, {"points", points}, {"muscles", muscles}, {"warnings", warningsToJson(atlas.warnings)}};
}

std::string formatScaledAtlasJson(const ScaledAtlas& atlas) { return formatJson(scaledAtlasToJson(atlas)); }

std::string formatScalingSummary(const ScaledAtlas& scaled, const std::map<std::string, BoneMapping>& bones,
                                 const std::string& atlas) {
  std::size_t mapped_points = 0, points = 0;
  for (const ScaledMuscle& muscle : scaled.muscles) {
    for (const ScaledPoint& p : muscle.points) {
      ++points;
      if (p.mapped) ++mapped_points;
    }
  }
  std::string out = fmt::format("scaled {} muscles of {}: {} of {} points mapped with {} bone fit(s)\n",
                                scaled.muscles.size(), atlas, mapped_points, points, bones.size());
  for (const auto& [body, mapping] : bones) {
    if (mapping.model.kind == ModelKind::Similarity) {
      out += fmt::format("  {}: s = {:.6f}, det R = {:+.0f}{}, fit RMS {:.3f} mm, FLE {:.3f} mm\n", body,
                         mapping.transform.scale, mapping.transform.determinant(),
                         mapping.mirrored ? " (mirror: side labels swapped)" : "", mapping.rms, mapping.fle);
    } else {
      out += fmt::format("  {}: {} model, det of its linear part {:+.4f}{}, predicted-error FLE {:.3f} mm\n", body,
                         modelKindName(mapping.model.kind), mapping.model.determinant(),
                         mapping.mirrored ? " (mirror: side labels swapped)" : "", mapping.error_fle);
    }
  }
  return out;
}

}  // namespace osteoscale
