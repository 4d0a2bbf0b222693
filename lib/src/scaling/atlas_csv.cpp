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


namespace {

constexpr const char* kRequiredColumns[] = {"muscle",      "body",        "origin_x",    "origin_y",      "origin_z",
                                            "insertion_x", "insertion_y", "insertion_z", "insertion_body"};

/// The table read a line at a time: the header's columns, then a muscle a row.
class AtlasCsvReader {
 public:
  AtlasCsvReader(const std::string& origin, std::optional<LengthUnit> declared_unit)
      : origin_(origin), declared_unit_(declared_unit) {
    table_.origin = origin;
  }

  void comment(std::string_view content, std::size_t line_number) {
    if (const auto unit = unitDirective(content, origin_, line_number)) {
      if (!table_.muscles.empty()) throw ParseError(origin_, line_number, "the unit line must come before the first muscle");
      resolveUnit(unit, declared_unit_, origin_, line_number);
      stated_ = unit;
    }
  }

  void record(std::string_view line, std::size_t line_number) {
    const std::vector<std::string> fields = splitRecord(line, origin_, line_number);
    if (header_.empty()) {
      readHeader(fields, line_number);
    } else {
      readMuscle(fields, line_number);
    }
  }

  AtlasTable finish() {
    if (header_.empty()) throw ParseError(origin_, 0, "no header line (the file is empty or only comments)");
    return std::move(table_);
  }

 private:
  void readHeader(const std::vector<std::string>& fields, std::size_t line_number) {
    header_ = fields;
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const std::string key = lowercase(fields[c]);
      if (column_.count(key) != 0) throw ParseError(origin_, line_number, fmt::format("column '{}' appears twice", fields[c]));
      column_[key] = c;
    }
    for (const char* required : kRequiredColumns) {
      if (column_.count(required) == 0) {
        throw ParseError(origin_, line_number,
                         fmt::format("the atlas header has no '{}' column (needed: muscle, body, origin_x, origin_y, "
                                     "origin_z, insertion_x, insertion_y, insertion_z, insertion_body)",
                                     required));
      }
    }
    while (column_.count(fmt::format("via{}_x", table_.via_points + 1)) != 0) {
      const std::size_t k = table_.via_points + 1;
      for (const char* suffix : {"_y", "_z", "_body"}) {
        if (column_.count(fmt::format("via{}{}", k, suffix)) == 0) {
          throw ParseError(origin_, line_number, fmt::format("via point {} has no 'via{}{}' column", k, k, suffix));
        }
      }
      ++table_.via_points;
    }
    const std::set<std::string> known = knownColumns();
    for (std::size_t c = 0; c < header_.size(); ++c) {
      if (known.count(lowercase(header_[c])) == 0) {
        table_.extra_columns.push_back(header_[c]);
        extra_indices_.push_back(c);
      }
    }
    table_.file_unit = resolveUnit(stated_, declared_unit_, origin_, line_number);
  }

  /// The columns the table's points use; the others are kept and passed through.
  std::set<std::string> knownColumns() const {
    std::set<std::string> known(std::begin(kRequiredColumns), std::end(kRequiredColumns));
    for (std::size_t k = 1; k <= table_.via_points; ++k) {
      for (const char* suffix : {"_x", "_y", "_z", "_body"}) known.insert(fmt::format("via{}{}", k, suffix));
    }
    // A scaled table read back: its frame columns say where each point is, and are
    // written afresh by the next scaling, so they are not passed through.
    for (const auto& [key, index] : column_) {
      const bool frame = key.size() > 6 && key.compare(key.size() - 6, 6, "_frame") == 0;
      if (frame && (key == "origin_frame" || key == "insertion_frame" ||
                    known.count(key.substr(0, key.size() - 6) + "_x") != 0)) {
        known.insert(key);
      }
    }
    return known;
  }

  void readMuscle(const std::vector<std::string>& fields, std::size_t line_number) {
    if (fields.size() != header_.size()) {
      throw ParseError(origin_, line_number,
                       fmt::format("expected {} fields as in the header, found {}", header_.size(), fields.size()));
    }
    AtlasMuscle muscle;
    muscle.line = line_number;
    muscle.name = fields[column_.at("muscle")];
    if (muscle.name.empty()) throw ParseError(origin_, line_number, "empty muscle name");
    checkPlainName(muscle.name, "muscle name", origin_, line_number);
    for (const std::string& field : fields) {
      if (!isValidUtf8(field)) throw ParseError(origin_, line_number, fmt::format("muscle row holds text that is not valid UTF-8"));
    }
    if (const auto seen = line_of_muscle_.find(muscle.name); seen != line_of_muscle_.end()) {
      throw ParseError(origin_, line_number, fmt::format("duplicate muscle '{}' (first on line {})", muscle.name, seen->second));
    }
    line_of_muscle_[muscle.name] = line_number;
    const Row row{fields, muscle.name, line_number};
    muscle.points.push_back(readPoint(row, "origin", "origin_", "body"));
    for (std::size_t k = 1; k <= table_.via_points; ++k) {
      const std::string body_column = fmt::format("via{}_body", k);
      if (trim(fields[column_.at(body_column)]).empty()) continue;  // this muscle has fewer via points
      muscle.points.push_back(readPoint(row, fmt::format("via{}", k), fmt::format("via{}_", k), body_column));
    }
    muscle.points.push_back(readPoint(row, "insertion", "insertion_", "insertion_body"));
    for (std::size_t c : extra_indices_) muscle.extra_values.push_back(fields[c]);
    table_.muscles.push_back(std::move(muscle));
  }

  struct Row {
    const std::vector<std::string>& fields;
    const std::string& muscle;
    std::size_t line;
  };

  /// A point of the row: its body and coordinates (in mm), or none where the frame
  /// column of a scaled table says it was omitted.
  AtlasPoint readPoint(const Row& row, const std::string& role, const std::string& prefix,
                       const std::string& body_column) const {
    AtlasPoint p;
    p.role = role;
    p.body = row.fields[column_.at(body_column)];
    checkPlainName(p.body, "body name", origin_, row.line);
    if (p.body.empty()) {
      throw ParseError(origin_, row.line, fmt::format("muscle '{}': {} has no body ('{}' is empty)", row.muscle, role,
                                                      header_[column_.at(body_column)]));
    }
    const auto frame = column_.find(prefix + "frame");
    if (frame != column_.end() && trim(row.fields[frame->second]) == "omitted") {
      for (int k = 0; k < 3; ++k) {
        const std::size_t c = column_.at(prefix + static_cast<char>('x' + k));
        if (!trim(row.fields[c]).empty()) {
          throw ParseError(origin_, row.line,
                           fmt::format("muscle '{}': {} is 'omitted' but {} holds '{}'; an omitted point has no "
                                       "coordinates",
                                       row.muscle, header_[frame->second], header_[c], text::printable(row.fields[c])));
        }
      }
      p.omitted = true;
      p.position.setConstant(std::numeric_limits<double>::quiet_NaN());
      return p;
    }
    const double to_mm = millimetresPer(table_.file_unit);
    for (int k = 0; k < 3; ++k) {
      const std::size_t c = column_.at(prefix + static_cast<char>('x' + k));
      p.position(k) = to_mm * parseNumber(row.fields[c], header_[c], "muscle '" + row.muscle + "'", origin_, row.line);
    }
    return p;
  }

  AtlasTable table_;
  const std::string& origin_;
  std::optional<LengthUnit> declared_unit_;
  std::optional<LengthUnit> stated_;
  std::vector<std::string> header_;
  std::map<std::string, std::size_t> column_;
  std::vector<std::size_t> extra_indices_;
  std::map<std::string, std::size_t> line_of_muscle_;
};

}  // namespace

AtlasTable parseAtlasCsv(std::string_view text, const std::string& origin, std::optional<LengthUnit> declared_unit) {
  AtlasCsvReader reader(origin, declared_unit);
  forEachLine(
      text, [&](std::string_view content, std::size_t line) { reader.comment(content, line); },
      [&](std::string_view line, std::size_t number) { reader.record(line, number); });
  return reader.finish();
}

AtlasTable readAtlasCsv(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit) {
  return parseAtlasCsv(readFile(path), path.string(), declared_unit);
}

}  // namespace osteoscale
