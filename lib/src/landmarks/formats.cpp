// Choosing a landmark file format by extension or name, and dispatching to its reader
// and writer.

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"

#include "csv_fields.h"

#include <fmt/format.h>

namespace osteoscale {

using landmarks_detail::lowercase;

LandmarkFormat landmarkFormatFromPath(const std::filesystem::path& path) {
  const std::string name = lowercase(path.filename().string());
  const auto ends_with = [&name](std::string_view suffix) {
    return name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  if (ends_with(".csv")) return LandmarkFormat::Csv;
  if (ends_with(".json")) return LandmarkFormat::SlicerJson;  // .mrk.json, as Slicer names them
  if (ends_with(".fcsv")) return LandmarkFormat::SlicerFcsv;
  if (ends_with(".pp")) return LandmarkFormat::MeshLabPp;
  throw InvalidArgumentError(fmt::format(
      "cannot tell the landmark format of '{}' from its extension (use .csv, .mrk.json, .fcsv or .pp, or give "
      "--format)",
      path.string()));
}

LandmarkFormat parseLandmarkFormat(std::string_view text) {
  const std::string t = lowercase(text);
  if (t == "csv") return LandmarkFormat::Csv;
  if (t == "mrk.json" || t == "json" || t == "slicer") return LandmarkFormat::SlicerJson;
  if (t == "fcsv") return LandmarkFormat::SlicerFcsv;
  if (t == "pp" || t == "meshlab") return LandmarkFormat::MeshLabPp;
  throw InvalidArgumentError(fmt::format("unknown landmark format '{}' (use csv, mrk.json, fcsv or pp)", text));
}

std::string_view landmarkFormatName(LandmarkFormat format) noexcept {
  switch (format) {
    case LandmarkFormat::Csv: return "csv";
    case LandmarkFormat::SlicerJson: return "mrk.json";
    case LandmarkFormat::SlicerFcsv: return "fcsv";
    case LandmarkFormat::MeshLabPp: return "pp";
  }
  return "csv";
}

LandmarkSet readLandmarks(const std::filesystem::path& path, std::optional<LandmarkFormat> format,
                          std::optional<LengthUnit> declared_unit) {
  const LandmarkFormat chosen = format ? *format : landmarkFormatFromPath(path);
  const std::string text = readFile(path);
  const std::string origin = path.string();
  switch (chosen) {
    case LandmarkFormat::Csv: return parseLandmarksCsv(text, origin, declared_unit);
    case LandmarkFormat::SlicerJson: return parseSlicerJson(text, origin, declared_unit);
    case LandmarkFormat::SlicerFcsv: return parseSlicerFcsv(text, origin, declared_unit);
    case LandmarkFormat::MeshLabPp: return parseMeshLabPp(text, origin, declared_unit);
  }
  return parseLandmarksCsv(text, origin, declared_unit);
}

std::string formatLandmarks(const LandmarkSet& set, LandmarkFormat format, LengthUnit unit) {
  switch (format) {
    case LandmarkFormat::Csv: return formatLandmarksCsv(set, unit);
    case LandmarkFormat::SlicerJson: return formatSlicerJson(set, unit);
    case LandmarkFormat::SlicerFcsv:
      if (unit != LengthUnit::Millimetre) {
        throw InvalidArgumentError(fmt::format(".fcsv files are always in mm; cannot write them in {}", unitName(unit)));
      }
      return formatSlicerFcsv(set);
    case LandmarkFormat::MeshLabPp: return formatMeshLabPp(set, unit);
  }
  return formatLandmarksCsv(set, unit);
}

void writeLandmarks(const std::filesystem::path& path, const LandmarkSet& set, std::optional<LandmarkFormat> format,
                    LengthUnit unit) {
  writeFileAtomically(path, formatLandmarks(set, format ? *format : landmarkFormatFromPath(path), unit));
}

}  // namespace osteoscale
