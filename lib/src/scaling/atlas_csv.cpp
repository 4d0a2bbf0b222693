// The atlas table: OpenSim-style muscle attachment CSV.

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/scaling/scaling.h"

#include "osteoscale/core/text_fields.h"

#include <fmt/format.h>

#include <limits>
#include <map>
#include <set>

namespace osteoscale {

using namespace text;


AtlasTable parseAtlasCsv(std::string_view text, const std::string& origin, std::optional<LengthUnit> declared_unit) {
  AtlasTable table;
  table.origin = origin;
  std::optional<LengthUnit> stated;
  std::vector<std::string> header;
  std::map<std::string, std::size_t> column;
  std::vector<std::size_t> extra_indices;
  std::map<std::string, std::size_t> line_of_muscle;
  const auto on_comment = [&](std::string_view content, std::size_t line_number) {
      if (const auto unit = unitDirective(content, origin, line_number)) {
        if (!table.muscles.empty()) throw ParseError(origin, line_number, "the unit line must come before the first muscle");
        resolveUnit(unit, declared_unit, origin, line_number);
        stated = unit;
      }
  };
  const auto on_record = [&](std::string_view line, std::size_t line_number) {
    const std::vector<std::string> fields = splitRecord(line, origin, line_number);
    if (header.empty()) {
      header = fields;
      for (std::size_t c = 0; c < fields.size(); ++c) {
        const std::string key = lowercase(fields[c]);
        if (column.count(key) != 0) throw ParseError(origin, line_number, fmt::format("column '{}' appears twice", fields[c]));
        column[key] = c;
      }
      for (const char* required : {"muscle", "body", "origin_x", "origin_y", "origin_z", "insertion_x", "insertion_y",
                                   "insertion_z", "insertion_body"}) {
        if (column.count(required) == 0) {
          throw ParseError(origin, line_number,
                           fmt::format("the atlas header has no '{}' column (needed: muscle, body, origin_x, origin_y, "
                                       "origin_z, insertion_x, insertion_y, insertion_z, insertion_body)",
                                       required));
        }
      }
      while (column.count(fmt::format("via{}_x", table.via_points + 1)) != 0) {
        const std::size_t k = table.via_points + 1;
        for (const char* suffix : {"_y", "_z", "_body"}) {
          if (column.count(fmt::format("via{}{}", k, suffix)) == 0) {
            throw ParseError(origin, line_number, fmt::format("via point {} has no 'via{}{}' column", k, k, suffix));
          }
        }
        ++table.via_points;
      }
      std::set<std::string> known{"muscle", "body", "origin_x", "origin_y", "origin_z", "insertion_x", "insertion_y",
                                  "insertion_z", "insertion_body"};
      for (std::size_t k = 1; k <= table.via_points; ++k) {
        for (const char* suffix : {"_x", "_y", "_z", "_body"}) known.insert(fmt::format("via{}{}", k, suffix));
      }
      // A scaled table read back: its frame columns say where each point is, and are
      // written afresh by the next scaling, so they are not passed through.
      for (const auto& [key, index] : column) {
        const bool frame = key.size() > 6 && key.compare(key.size() - 6, 6, "_frame") == 0;
        if (frame && (key == "origin_frame" || key == "insertion_frame" ||
                      known.count(key.substr(0, key.size() - 6) + "_x") != 0)) {
          known.insert(key);
        }
      }
      for (std::size_t c = 0; c < header.size(); ++c) {
        if (known.count(lowercase(header[c])) == 0) {
          table.extra_columns.push_back(header[c]);
          extra_indices.push_back(c);
        }
      }
      table.file_unit = resolveUnit(stated, declared_unit, origin, line_number);
      return;
    }
    if (fields.size() != header.size()) {
      throw ParseError(origin, line_number,
                       fmt::format("expected {} fields as in the header, found {}", header.size(), fields.size()));
    }
    AtlasMuscle muscle;
    muscle.line = line_number;
    muscle.name = fields[column["muscle"]];
    if (muscle.name.empty()) throw ParseError(origin, line_number, "empty muscle name");
    checkPlainName(muscle.name, "muscle name", origin, line_number);
    for (const std::string& field : fields) {
      if (!isValidUtf8(field)) throw ParseError(origin, line_number, fmt::format("muscle row holds text that is not valid UTF-8"));
    }
    if (const auto seen = line_of_muscle.find(muscle.name); seen != line_of_muscle.end()) {
      throw ParseError(origin, line_number, fmt::format("duplicate muscle '{}' (first on line {})", muscle.name, seen->second));
    }
    line_of_muscle[muscle.name] = line_number;
    const double to_mm = millimetresPer(table.file_unit);
    const auto point = [&](const std::string& role, const std::string& prefix, const std::string& body_column) {
      AtlasPoint p;
      p.role = role;
      p.body = fields[column[body_column]];
      checkPlainName(p.body, "body name", origin, line_number);
      if (p.body.empty()) {
        throw ParseError(origin, line_number, fmt::format("muscle '{}': {} has no body ('{}' is empty)", muscle.name, role,
                                                          header[column[body_column]]));
      }
      const auto frame = column.find(prefix + "frame");
      if (frame != column.end() && trim(fields[frame->second]) == "omitted") {
        for (int k = 0; k < 3; ++k) {
          const std::size_t c = column[prefix + static_cast<char>('x' + k)];
          if (!trim(fields[c]).empty()) {
            throw ParseError(origin, line_number,
                             fmt::format("muscle '{}': {} is 'omitted' but {} holds '{}'; an omitted point has no "
                                         "coordinates",
                                         muscle.name, header[frame->second], header[c], text::printable(fields[c])));
          }
        }
        p.omitted = true;
        p.position.setConstant(std::numeric_limits<double>::quiet_NaN());
        return p;
      }
      for (int k = 0; k < 3; ++k) {
        const std::string key = prefix + static_cast<char>('x' + k);
        p.position(k) = to_mm * parseNumber(fields[column[key]], header[column[key]], "muscle '" + muscle.name + "'", origin, line_number);
      }
      return p;
    };
    muscle.points.push_back(point("origin", "origin_", "body"));
    for (std::size_t k = 1; k <= table.via_points; ++k) {
      const std::string body_column = fmt::format("via{}_body", k);
      if (trim(fields[column[body_column]]).empty()) continue;  // this muscle has fewer via points
      muscle.points.push_back(point(fmt::format("via{}", k), fmt::format("via{}_", k), body_column));
    }
    muscle.points.push_back(point("insertion", "insertion_", "insertion_body"));
    for (std::size_t c : extra_indices) muscle.extra_values.push_back(fields[c]);
    table.muscles.push_back(std::move(muscle));
  };
  forEachLine(text, on_comment, on_record);
  if (header.empty()) throw ParseError(origin, 0, "no header line (the file is empty or only comments)");
  return table;
}

AtlasTable readAtlasCsv(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit) {
  return parseAtlasCsv(readFile(path), path.string(), declared_unit);
}

}  // namespace osteoscale
