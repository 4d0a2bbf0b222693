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

namespace {

/// The table read a line at a time: the header's columns, then a landmark a row.
class LandmarkCsvReader {
 public:
  LandmarkCsvReader(std::string_view text, const std::string& origin, std::optional<LengthUnit> declared_unit)
      : origin_(origin), declared_unit_(declared_unit) {
    set_.origin = origin;
    set_.file_unit = declared_unit.value_or(LengthUnit::Millimetre);
    // At most a landmark a line: a table of 10^6 rows is then not moved as it grows.
    set_.landmarks.reserve(static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1);
  }

  /// A `# unit: ...` line, before the first landmark and once.
  void comment(std::string_view content, std::size_t line_number) {
    const auto unit = unitDirective(content, origin_, line_number);
    if (!unit) return;
    if (!set_.landmarks.empty()) throw ParseError(origin_, line_number, "the unit line must come before the first landmark");
    resolveUnit(unit, declared_unit_, origin_, line_number);
    if (file_unit_ && *file_unit_ != *unit) {
      throw ParseError(origin_, line_number,
                       fmt::format("a second unit line says {} after {}", unitName(*unit), unitName(*file_unit_)));
    }
    file_unit_ = unit;
    set_.file_unit = *unit;
  }

  void record(std::string_view line, std::size_t line_number) {
    const std::vector<std::string> fields = splitRecord(line, origin_, line_number);
    if (!columns_) {
      readHeader(fields, line, line_number);
    } else {
      readLandmark(fields, line_number);
    }
  }

  LandmarkSet finish() {
    if (!columns_) throw ParseError(origin_, 0, "no header line 'name,x,y,z[,weight]' (the file is empty or only comments)");
    line_of_name_.check(set_, origin_);
    return std::move(set_);
  }

 private:
  void readHeader(const std::vector<std::string>& fields, std::string_view line, std::size_t line_number) {
    header_ = fields;
    std::unordered_map<std::string, std::size_t> index;
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const std::string key = lowercase(fields[c]);
      if (index.count(key) != 0) throw ParseError(origin_, line_number, fmt::format("header names column '{}' twice", fields[c]));
      index[key] = c;
    }
    std::array<std::size_t, 4> columns{};
    const std::array<const char*, 4> required{"name", "x", "y", "z"};
    for (std::size_t k = 0; k < required.size(); ++k) {
      const auto found = index.find(required[k]);
      if (found == index.end()) {
        throw ParseError(origin_, line_number,
                         fmt::format("the header has no '{}' column; expected 'name,x,y,z[,weight]', got '{}'",
                                     required[k], printable(trim(line))));
      }
      columns[k] = found->second;
    }
    columns_ = columns;
    if (const auto found = index.find("weight"); found != index.end()) weight_column_ = found->second;
  }

  /// A coordinate or the weight; the message's "landmark '<name>'" is made only for a
  /// field that is not a number.
  double number(const std::string& field, std::string_view what, const std::string& name, std::size_t line_number) const {
    const std::optional<double> value = tryParseNumber(field);
    return value ? *value : parseNumber(field, what, "landmark '" + name + "'", origin_, line_number);
  }

  void readLandmark(const std::vector<std::string>& fields, std::size_t line_number) {
    if (fields.size() != header_.size()) {
      throw ParseError(origin_, line_number,
                       fmt::format("expected {} fields as in the header, found {}", header_.size(), fields.size()));
    }
    const auto& columns = *columns_;
    Landmark landmark;
    landmark.name = fields[columns[0]];
    if (weight_column_) {
      landmark.weight = number(fields[*weight_column_], "weight", landmark.name, line_number);
      if (landmark.weight < 0.0) {
        throw ParseError(origin_, line_number,
                         fmt::format("landmark '{}': weight {} is negative (0 marks a missing landmark)", landmark.name,
                                     landmark.weight));
      }
    }
    const bool all_empty = trim(fields[columns[1]]).empty() && trim(fields[columns[2]]).empty() &&
                           trim(fields[columns[3]]).empty();
    if (all_empty && landmark.weight == 0.0) {
      landmark.position.setConstant(std::numeric_limits<double>::quiet_NaN());  // missing: no position
    } else {
      const double to_mm = millimetresPer(set_.file_unit);
      for (int axis = 0; axis < 3; ++axis) {
        const std::size_t column = columns[static_cast<std::size_t>(axis) + 1];
        landmark.position(axis) = to_mm * number(fields[column], header_[column], landmark.name, line_number);
      }
    }
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const bool known = c == columns[0] || c == columns[1] || c == columns[2] || c == columns[3] ||
                         (weight_column_ && c == *weight_column_);
      if (!known) landmark.extra.emplace_back(header_[c], fields[c]);
    }
    appendUnique(set_, std::move(landmark), origin_, line_number, line_of_name_);
  }

  LandmarkSet set_;
  const std::string& origin_;
  std::optional<LengthUnit> declared_unit_;
  std::optional<LengthUnit> file_unit_;  // from a `# unit: ...` line
  std::optional<std::array<std::size_t, 4>> columns_;  // name, x, y, z
  std::optional<std::size_t> weight_column_;
  std::vector<std::string> header_;
  UniqueNames line_of_name_;
};

}  // namespace

LandmarkSet parseLandmarksCsv(std::string_view text, const std::string& origin,
                              std::optional<LengthUnit> declared_unit) {
  LandmarkCsvReader reader(text, origin, declared_unit);
  forEachLine(
      text, [&](std::string_view content, std::size_t line) { reader.comment(content, line); },
      [&](std::string_view line, std::size_t number) { reader.record(line, number); });
  return reader.finish();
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
