// Landmark CSV: `name,x,y,z[,weight]` with a required header.
//
// The tokenizer follows RFC 4180 (quoted fields, "" for a quote inside one). A quoted
// field may not span lines: landmark names never contain line breaks, and refusing
// them keeps every error on the line where it is.

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"

#include "csv_fields.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>

namespace osteoscale {

using namespace landmarks_detail;

LandmarkSet parseLandmarksCsv(std::string_view text, const std::string& origin,
                              std::optional<LengthUnit> declared_unit) {
  LandmarkSet set;
  set.origin = origin;
  set.file_unit = declared_unit.value_or(LengthUnit::Millimetre);
  // At most a landmark a line: a table of 10^6 rows is then not moved as it grows.
  set.landmarks.reserve(static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1);
  std::optional<LengthUnit> file_unit;  // from a `# unit: ...` line

  std::optional<std::array<std::size_t, 4>> coordinate_columns;  // name, x, y, z
  std::optional<std::size_t> weight_column;
  std::vector<std::string> header;
  UniqueNames line_of_name;

  const auto on_comment = [&](std::string_view content, std::size_t line_number) {
      if (const auto unit = unitDirective(content, origin, line_number)) {
        if (!set.landmarks.empty()) {
          throw ParseError(origin, line_number, "the unit line must come before the first landmark");
        }
        resolveUnit(unit, declared_unit, origin, line_number);
        if (file_unit && *file_unit != *unit) {
          throw ParseError(origin, line_number,
                           fmt::format("a second unit line says {} after {}", unitName(*unit), unitName(*file_unit)));
        }
        file_unit = unit;
        set.file_unit = *unit;
      }
  };
  const auto on_record = [&](std::string_view line, std::size_t line_number) {
    std::vector<std::string> fields = splitRecord(line, origin, line_number);
    if (!coordinate_columns) {
      header = fields;
      std::unordered_map<std::string, std::size_t> index;
      for (std::size_t c = 0; c < fields.size(); ++c) {
        const std::string key = lowercase(fields[c]);
        if (index.count(key) != 0) {
          throw ParseError(origin, line_number, fmt::format("header names column '{}' twice", fields[c]));
        }
        index[key] = c;
      }
      std::array<std::size_t, 4> columns{};
      const std::array<const char*, 4> required{"name", "x", "y", "z"};
      for (std::size_t k = 0; k < required.size(); ++k) {
        const auto found = index.find(required[k]);
        if (found == index.end()) {
          throw ParseError(origin, line_number,
                           fmt::format("the header has no '{}' column; expected 'name,x,y,z[,weight]', got '{}'",
                                       required[k], printable(trim(line))));
        }
        columns[k] = found->second;
      }
      coordinate_columns = columns;
      if (const auto found = index.find("weight"); found != index.end()) weight_column = found->second;
      return;
    }

    if (fields.size() != header.size()) {
      throw ParseError(origin, line_number,
                       fmt::format("expected {} fields as in the header, found {}", header.size(), fields.size()));
    }
    const auto& columns = *coordinate_columns;
    const double to_mm = millimetresPer(set.file_unit);
    Landmark landmark;
    landmark.name = fields[columns[0]];
    // The message's "landmark '<name>'" is made only for a field that is not a number.
    const auto number = [&](std::size_t column, std::string_view what) {
      const std::optional<double> value = tryParseNumber(fields[column]);
      return value ? *value : parseNumber(fields[column], what, "landmark '" + landmark.name + "'", origin, line_number);
    };
    if (weight_column) {
      landmark.weight = number(*weight_column, "weight");
      if (landmark.weight < 0.0) {
        throw ParseError(origin, line_number,
                         fmt::format("landmark '{}': weight {} is negative (0 marks a missing landmark)",
                                     landmark.name, landmark.weight));
      }
    }
    const bool all_empty = trim(fields[columns[1]]).empty() && trim(fields[columns[2]]).empty() &&
                           trim(fields[columns[3]]).empty();
    if (all_empty && landmark.weight == 0.0) {
      landmark.position.setConstant(std::numeric_limits<double>::quiet_NaN());  // missing: no position
    } else {
      for (int axis = 0; axis < 3; ++axis) {
        const std::size_t column = columns[static_cast<std::size_t>(axis) + 1];
        landmark.position(axis) = to_mm * number(column, header[column]);
      }
    }
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const bool known = c == columns[0] || c == columns[1] || c == columns[2] || c == columns[3] ||
                         (weight_column && c == *weight_column);
      if (!known) landmark.extra.emplace_back(header[c], fields[c]);
    }
    appendUnique(set, std::move(landmark), origin, line_number, line_of_name);
  };
  forEachLine(text, on_comment, on_record);
  if (!coordinate_columns) {
    throw ParseError(origin, 0, "no header line 'name,x,y,z[,weight]' (the file is empty or only comments)");
  }
  line_of_name.check(set, origin);
  return set;
}

LandmarkSet readLandmarksCsv(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit) {
  return parseLandmarksCsv(readFile(path), path.string(), declared_unit);
}

std::string formatLandmarksCsv(const LandmarkSet& set, LengthUnit unit) {
  const double mm_per_unit = millimetresPer(unit);
  std::string out = fmt::format("# unit: {}\nname,x,y,z,weight", unitName(unit));
  // The union of the extra columns, in order of first appearance; a landmark without
  // one gets an empty field, so every row has the header's field count.
  std::vector<std::string> extra_columns;
  for (const Landmark& landmark : set.landmarks) {
    for (const auto& [column, value] : landmark.extra) {
      if (std::find(extra_columns.begin(), extra_columns.end(), column) == extra_columns.end()) {
        extra_columns.push_back(column);
      }
    }
  }
  for (const std::string& column : extra_columns) out += "," + quoteIfNeeded(column);
  out += "\n";
  for (const Landmark& landmark : set.landmarks) {
    out += quoteIfNeeded(landmark.name);
    for (int axis = 0; axis < 3; ++axis) {
      const double value = landmark.position(axis) / mm_per_unit;
      out += std::isfinite(value) ? fmt::format(",{:.17g}", value) : std::string(",");  // a missing position
    }
    out += fmt::format(",{:.17g}", landmark.weight);
    for (const std::string& column : extra_columns) {
      std::string value;
      for (const auto& [key, text] : landmark.extra) {
        if (key == column) value = text;
      }
      out += "," + quoteIfNeeded(value);
    }
    out += "\n";
  }
  return out;
}

void writeLandmarksCsv(const std::filesystem::path& path, const LandmarkSet& set, LengthUnit unit) {
  writeFileAtomically(path, formatLandmarksCsv(set, unit));
}

}  // namespace osteoscale
