// Legacy 3D Slicer fiducial lists (.fcsv), Slicer 4.x to 5.x:
//   # Markups fiducial file version = 4.11
//   # CoordinateSystem = LPS            (4.11+; older files say 0 for RAS, 1 for LPS)
//   # columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID
// Coordinates are in mm. A control point whose coordinates are NaN is missing.

#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"

#include "csv_fields.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>

namespace osteoscale {

using namespace landmarks_detail;

namespace {

const std::vector<std::string> kDefaultColumns{"id", "x",   "y",    "z",     "ow",   "ox",   "oy",
                                               "oz", "vis", "sel", "lock", "label", "desc", "associatedNodeID"};

/// The value after '=' in a header comment such as "# CoordinateSystem = LPS".
std::optional<std::string> headerValue(std::string_view comment, std::string_view key) {
  std::string_view body = trim(comment.substr(1));
  if (lowercase(body.substr(0, key.size())) != lowercase(key)) return std::nullopt;
  body = trim(body.substr(key.size()));
  if (body.empty() || body.front() != '=') return std::nullopt;
  return std::string(trim(body.substr(1)));
}

bool isNan(const std::string& text) { return lowercase(trim(text)) == "nan"; }

}  // namespace

LandmarkSet parseSlicerFcsv(std::string_view text, const std::string& origin, std::optional<LengthUnit> declared_unit) {
  LandmarkSet set;
  set.origin = origin;
  set.file_unit = resolveUnit(LengthUnit::Millimetre, declared_unit, origin, 0);
  bool lps = false;  // files before Slicer 4.11 without the line are RAS
  std::vector<std::string> columns = kDefaultColumns;
  UniqueNames seen;
  bool saw_version = false;

  const auto on_comment = [&](std::string_view content, std::size_t line_number) {
      if (headerValue(content, "Markups fiducial file version")) saw_version = true;
      if (const auto system = headerValue(content, "CoordinateSystem")) {
        if (*system == "LPS" || *system == "1") lps = true;
        else if (*system == "RAS" || *system == "0") lps = false;
        else {
          throw ParseError(origin, line_number,
                           fmt::format("CoordinateSystem '{}' is not LPS, RAS, 0 (RAS) or 1 (LPS)", *system));
        }
      }
      if (const auto list = headerValue(content, "columns")) {
        columns = splitRecord(*list, origin, line_number);
      }
  };
  const auto on_record = [&](std::string_view line, std::size_t line_number) {
    if (!saw_version) {
      throw ParseError(origin, line_number, "not a Slicer .fcsv file: no '# Markups fiducial file version' line");
    }
    const auto column_of = [&](const char* name) -> std::size_t {
      for (std::size_t c = 0; c < columns.size(); ++c) {
        if (lowercase(columns[c]) == lowercase(name)) return c;
      }
      throw ParseError(origin, line_number, fmt::format("the columns line has no '{}' column", name));
    };
    const std::size_t cx = column_of("x"), cy = column_of("y"), cz = column_of("z"), cl = column_of("label");
    const std::vector<std::string> fields = splitRecord(line, origin, line_number);
    const std::size_t needed = std::max({cx, cy, cz, cl}) + 1;
    if (fields.size() < needed) {  // more columns than declared are tolerated
      throw ParseError(origin, line_number,
                       fmt::format("expected at least {} fields (up to 'label'), found {}", needed, fields.size()));
    }
    Landmark landmark;
    landmark.name = fields[cl];
    const std::size_t coordinate_columns[3] = {cx, cy, cz};
    const bool missing = isNan(fields[cx]) && isNan(fields[cy]) && isNan(fields[cz]);
    if (missing) {
      landmark.weight = 0.0;
      landmark.position.setConstant(std::numeric_limits<double>::quiet_NaN());
    } else {
      for (int k = 0; k < 3; ++k) {
        landmark.position(k) =
            parseNumber(fields[coordinate_columns[k]], columns[coordinate_columns[k]], "landmark '" + landmark.name + "'", origin, line_number);
      }
      if (!lps) landmark.position = landmark.position.cwiseProduct(Eigen::Vector3d(-1.0, -1.0, 1.0));
    }
    for (const char* key : {"desc"}) {
      for (std::size_t c = 0; c < columns.size() && c < fields.size(); ++c) {
        if (columns[c] == key && !fields[c].empty()) landmark.extra.emplace_back("description", fields[c]);
      }
    }
    appendUnique(set, std::move(landmark), origin, line_number, seen);
  };
  forEachLine(text, on_comment, on_record);
  if (!saw_version) throw ParseError(origin, 0, "not a Slicer .fcsv file: no '# Markups fiducial file version' line");
  seen.check(set, origin);
  return set;
}

std::string formatSlicerFcsv(const LandmarkSet& set) {
  std::string out =
      "# Markups fiducial file version = 4.11\n"
      "# CoordinateSystem = LPS\n"
      "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n";
  std::size_t id = 1;
  for (const Landmark& landmark : set.landmarks) {
    std::string description;
    for (const auto& [key, value] : landmark.extra) {
      if (key == "description") description = value;
    }
    const bool missing = landmark.weight == 0.0 || !landmark.position.allFinite();
    const std::string coordinates =
        missing ? std::string("nan,nan,nan")
                : fmt::format("{:.17g},{:.17g},{:.17g}", landmark.position.x(), landmark.position.y(),
                              landmark.position.z());
    out += fmt::format("vtkMRMLMarkupsFiducialNode_{},{},0,0,0,1,1,1,0,{},{},\n", id++, coordinates,
                       quoteIfNeeded(landmark.name), quoteIfNeeded(description));
  }
  return out;
}

}  // namespace osteoscale
