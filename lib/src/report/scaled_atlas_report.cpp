#include "osteoscale/report.h"

#include "json_numbers.h"

#include "osteoscale/text_fields.h"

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
  std::string out = fmt::format("# unit: {}\n# scaled by osteoscale: each point mapped with the fit of its own bone\n",
                                unitName(unit));
  std::vector<std::string> header{"muscle", "body", "origin_x", "origin_y", "origin_z", "insertion_x", "insertion_y",
                                  "insertion_z", "insertion_body"};
  for (std::size_t k = 1; k <= vias; ++k) {
    for (const char* suffix : {"_x", "_y", "_z", "_body"}) header.push_back(fmt::format("via{}{}", k, suffix));
  }
  for (const std::string& column : atlas.atlas.extra_columns) header.push_back(column);
  header.push_back("mapping");
  std::vector<std::string> quoted;
  for (const std::string& h : header) quoted.push_back(text::quoteIfNeeded(h));
  out += fmt::format("{}\n", fmt::join(quoted, ","));
  const auto coordinate = [&](double value) { return fmt::format("{:.9g}", value * per_mm); };
  for (const ScaledMuscle& muscle : atlas.muscles) {
    const ScaledPoint& origin = muscle.points.front();
    const ScaledPoint& insertion = muscle.points.back();
    std::vector<std::string> row{muscle.subject_name, origin.subject_body};
    for (int k = 0; k < 3; ++k) row.push_back(coordinate(origin.subject(k)));
    for (int k = 0; k < 3; ++k) row.push_back(coordinate(insertion.subject(k)));
    row.push_back(insertion.subject_body);
    for (std::size_t k = 1; k <= vias; ++k) {
      const ScaledPoint* via = nullptr;
      for (const ScaledPoint& p : muscle.points) {
        if (p.role == fmt::format("via{}", k)) via = &p;
      }
      for (int c = 0; c < 3; ++c) row.push_back(via ? coordinate(via->subject(c)) : std::string());
      row.push_back(via ? via->subject_body : std::string());
    }
    for (const std::string& value : muscle.extra_values) row.push_back(value);
    std::set<std::string> unmapped;
    for (const ScaledPoint& p : muscle.points) {
      if (!p.mapped) unmapped.insert(p.specimen_body);
    }
    row.push_back(unmapped.empty() ? std::string("mapped")
                                   : fmt::format("unmapped: no fit for {}", fmt::join(unmapped, " and ")));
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
                        {"predicted_tre", number(p.predicted_tre)},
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
  return {{"unit", "mm"}, {"points", points}, {"muscles", muscles}, {"warnings", atlas.warnings}};
}

}  // namespace osteoscale
