// Landmark CSV: `name,x,y,z[,weight]` with a required header.
//
// The tokenizer follows RFC 4180 (quoted fields, "" for a quote inside one). A quoted
// field may not span lines: landmark names never contain line breaks, and refusing
// them keeps every error on the line where it is.

#include "osteoscale/atomic_file.h"
#include "osteoscale/error.h"
#include "osteoscale/landmarks.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <optional>
#include <unordered_map>

namespace osteoscale {

namespace {

std::string_view trim(std::string_view text) {
  const auto is_space = [](char c) { return c == ' ' || c == '\t'; };
  while (!text.empty() && is_space(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_space(text.back())) text.remove_suffix(1);
  return text;
}

std::string lowercase(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

/// Splits one CSV record into fields (unquoted, outer white space trimmed).
std::vector<std::string> splitRecord(std::string_view line, const std::string& origin, std::size_t line_number) {
  std::vector<std::string> fields;
  std::string field;
  std::size_t i = 0;
  while (true) {
    field.clear();
    // Skip leading blanks before a possible opening quote.
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i < line.size() && line[i] == '"') {
      ++i;
      bool closed = false;
      while (i < line.size()) {
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            field.push_back('"');
            i += 2;
            continue;
          }
          closed = true;
          ++i;
          break;
        }
        field.push_back(line[i++]);
      }
      if (!closed) throw ParseError(origin, line_number, "unterminated quoted field");
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      if (i < line.size() && line[i] != ',') {
        throw ParseError(origin, line_number, fmt::format("unexpected character '{}' after a quoted field", line[i]));
      }
      fields.push_back(field);
    } else {
      const std::size_t end = std::min(line.find(',', i), line.size());
      fields.emplace_back(trim(line.substr(i, end - i)));
      i = end;
    }
    if (i >= line.size()) break;
    ++i;  // the comma
  }
  return fields;
}

/// A finite double from the whole of @p text (locale-independent).
double parseNumber(const std::string& text, std::string_view column, const std::string& landmark,
                   const std::string& origin, std::size_t line_number) {
  const std::string_view body = trim(text);
  double value = 0.0;
  const char* first = body.data();
  const char* last = body.data() + body.size();
  if (!body.empty() && *first == '+') ++first;  // from_chars rejects a leading '+'
  const auto [end, error] = std::from_chars(first, last, value);
  if (error == std::errc::result_out_of_range && end == last) {
    throw ParseError(origin, line_number,
                     fmt::format("landmark '{}': {} is out of range: '{}'", landmark, column, text));
  }
  if (body.empty() || error != std::errc() || end != last) {
    throw ParseError(origin, line_number,
                     fmt::format("landmark '{}': {} is not a number: '{}'", landmark, column, text));
  }
  if (!std::isfinite(value)) {
    throw ParseError(origin, line_number,
                     fmt::format("landmark '{}': {} is not finite: '{}'", landmark, column, text));
  }
  return value;
}

/// The unit named by a comment line `# unit: m` (or `# units = m`), if it is one.
std::optional<LengthUnit> unitDirective(std::string_view comment, const std::string& origin, std::size_t line_number) {
  std::string_view body = trim(comment.substr(1));
  const std::string lower = lowercase(body.substr(0, std::min<std::size_t>(body.size(), 5)));
  std::size_t keyword = 0;
  if (lower.rfind("units", 0) == 0) keyword = 5;
  else if (lower.rfind("unit", 0) == 0) keyword = 4;
  else return std::nullopt;
  body = trim(body.substr(keyword));
  if (body.empty() || (body.front() != ':' && body.front() != '=')) return std::nullopt;
  const std::string_view value = trim(body.substr(1));
  try {
    return parseLengthUnit(value);
  } catch (const InvalidArgumentError&) {
    throw ParseError(origin, line_number, fmt::format("unknown unit '{}' (use mm, cm or m)", value));
  }
}

std::string quoteIfNeeded(const std::string& field) {
  if (field.find_first_of(",\"\r\n#") == std::string::npos && trim(field) == field) return field;
  std::string quoted = "\"";
  for (char c : field) {
    if (c == '"') quoted += "\"\"";
    else quoted += c;
  }
  return quoted + "\"";
}

}  // namespace

LandmarkSet parseLandmarksCsv(std::string_view text, const std::string& origin,
                              std::optional<LengthUnit> declared_unit) {
  LandmarkSet set;
  set.origin = origin;
  set.file_unit = declared_unit.value_or(LengthUnit::Millimetre);
  std::optional<LengthUnit> file_unit;  // from a `# unit: ...` line

  constexpr std::string_view kBom = "\xEF\xBB\xBF";
  if (text.substr(0, kBom.size()) == kBom) text.remove_prefix(kBom.size());

  std::optional<std::array<std::size_t, 4>> coordinate_columns;  // name, x, y, z
  std::optional<std::size_t> weight_column;
  std::vector<std::string> header;
  std::unordered_map<std::string, std::size_t> line_of_name;

  std::size_t line_number = 0;
  std::size_t position = 0;
  while (position <= text.size()) {
    const std::size_t newline = text.find('\n', position);
    std::string_view line = text.substr(position, newline == std::string_view::npos ? std::string_view::npos
                                                                                   : newline - position);
    position = newline == std::string_view::npos ? text.size() + 1 : newline + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string_view content = trim(line);
    if (content.empty()) continue;
    if (content.front() == '#') {
      if (const auto unit = unitDirective(content, origin, line_number)) {
        if (!set.landmarks.empty()) {
          throw ParseError(origin, line_number, "the unit line must come before the first landmark");
        }
        if (declared_unit && *declared_unit != *unit) {
          throw ParseError(origin, line_number,
                           fmt::format("the file says its unit is {} but {} was declared", unitName(*unit),
                                       unitName(*declared_unit)));
        }
        if (file_unit && *file_unit != *unit) {
          throw ParseError(origin, line_number,
                           fmt::format("a second unit line says {} after {}", unitName(*unit), unitName(*file_unit)));
        }
        file_unit = unit;
        set.file_unit = *unit;
      }
      continue;
    }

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
                                       required[k], std::string(content)));
        }
        columns[k] = found->second;
      }
      coordinate_columns = columns;
      if (const auto found = index.find("weight"); found != index.end()) weight_column = found->second;
      continue;
    }

    if (fields.size() != header.size()) {
      throw ParseError(origin, line_number,
                       fmt::format("expected {} fields as in the header, found {}", header.size(), fields.size()));
    }
    const auto& columns = *coordinate_columns;
    const double to_mm = millimetresPer(set.file_unit);
    Landmark landmark;
    landmark.name = fields[columns[0]];
    if (landmark.name.empty()) throw ParseError(origin, line_number, "empty landmark name");
    if (const auto seen = line_of_name.find(landmark.name); seen != line_of_name.end()) {
      throw ParseError(origin, line_number,
                       fmt::format("duplicate landmark name '{}' (first on line {})", landmark.name, seen->second));
    }
    line_of_name[landmark.name] = line_number;
    for (int axis = 0; axis < 3; ++axis) {
      const std::size_t column = columns[static_cast<std::size_t>(axis) + 1];
      landmark.position(axis) = to_mm * parseNumber(fields[column], header[column], landmark.name, origin, line_number);
    }
    if (weight_column) {
      landmark.weight = parseNumber(fields[*weight_column], "weight", landmark.name, origin, line_number);
      if (landmark.weight < 0.0) {
        throw ParseError(origin, line_number,
                         fmt::format("landmark '{}': weight {} is negative (0 marks a missing landmark)",
                                     landmark.name, landmark.weight));
      }
    }
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const bool known = c == columns[0] || c == columns[1] || c == columns[2] || c == columns[3] ||
                         (weight_column && c == *weight_column);
      if (!known) landmark.extra.emplace_back(header[c], fields[c]);
    }
    set.landmarks.push_back(std::move(landmark));
  }
  if (!coordinate_columns) {
    throw ParseError(origin, 0, "no header line 'name,x,y,z[,weight]' (the file is empty or only comments)");
  }
  return set;
}

LandmarkSet readLandmarksCsv(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit) {
  return parseLandmarksCsv(readFile(path), path.string(), declared_unit);
}

std::string formatLandmarksCsv(const LandmarkSet& set, LengthUnit unit) {
  const double mm_per_unit = millimetresPer(unit);
  std::string out = fmt::format("# unit: {}\nname,x,y,z,weight", unitName(unit));
  const std::vector<std::pair<std::string, std::string>> no_extra;
  const auto& extra_columns = set.landmarks.empty() ? no_extra : set.landmarks.front().extra;
  for (const auto& [column, value] : extra_columns) out += "," + quoteIfNeeded(column);
  out += "\n";
  for (const Landmark& landmark : set.landmarks) {
    out += fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g}", quoteIfNeeded(landmark.name),
                       landmark.position.x() / mm_per_unit, landmark.position.y() / mm_per_unit,
                       landmark.position.z() / mm_per_unit, landmark.weight);
    for (const auto& [column, value] : landmark.extra) out += "," + quoteIfNeeded(value);
    out += "\n";
  }
  return out;
}

void writeLandmarksCsv(const std::filesystem::path& path, const LandmarkSet& set, LengthUnit unit) {
  writeFileAtomically(path, formatLandmarksCsv(set, unit));
}

}  // namespace osteoscale
