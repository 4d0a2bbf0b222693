// 3D Slicer markups JSON (.mrk.json): point lists ("Fiducial" markups).
// Positions are converted to LPS and millimetres; Slicer's RAS differs from LPS by
// the sign of x and y.

#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"

#include "csv_fields.h"
#include "core/json_input.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>

namespace osteoscale {

using namespace landmarks_detail;

namespace {

constexpr const char* kSchema =
    "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/"
    "markups-schema-v1.0.3.json#";

const Eigen::Vector3d kRasToLps(-1.0, -1.0, 1.0);

[[noreturn]] void fail(const std::string& origin, const std::string& where, const std::string& what) {
  throw ParseError(origin, 0, fmt::format("{}: {}", where, what));
}

std::string stringMember(const nlohmann::json& object, const char* key, const std::string& fallback,
                         const std::string& origin, const std::string& where) {
  const auto found = object.find(key);
  if (found == object.end()) return fallback;
  if (!found->is_string()) fail(origin, where, fmt::format("'{}' must be a string, not {}", key, found->dump()));
  return found->get<std::string>();
}

/// A point list's frame: what its control points are multiplied by, axis by axis, to be
/// in LPS and mm.
struct PointListFrame {
  Eigen::Vector3d to_lps = Eigen::Vector3d::Ones();
  double to_mm = 1.0;
};

/// A point list's coordinateSystem and coordinateUnits, the unit the same as every
/// earlier list's; sets @p set's file unit.
PointListFrame pointListFrame(const nlohmann::json& markup, const std::string& origin, const std::string& where,
                              std::optional<LengthUnit> declared_unit, std::optional<LengthUnit>& file_unit,
                              LandmarkSet& set) {
  const std::string system = stringMember(markup, "coordinateSystem", "LPS", origin, where);
  if (system != "LPS" && system != "RAS") {
    fail(origin, where, fmt::format("coordinateSystem '{}' is neither LPS nor RAS", system));
  }
  const std::string unit_text = stringMember(markup, "coordinateUnits", "mm", origin, where);
  LengthUnit unit;
  try {
    unit = parseLengthUnit(unit_text);
  } catch (const InvalidArgumentError&) {
    fail(origin, where, fmt::format("unknown coordinateUnits '{}' (use mm, cm or m)", unit_text));
  }
  if (file_unit && *file_unit != unit) {
    fail(origin, where, fmt::format("coordinateUnits {} differs from the {} of an earlier point list", unitName(unit),
                                    unitName(*file_unit)));
  }
  file_unit = unit;
  set.file_unit = resolveUnit(unit, declared_unit, origin, 0);
  return {system == "RAS" ? kRasToLps : Eigen::Vector3d::Ones(), millimetresPer(unit)};
}

/// One control point: its label (or id), status, position and description. Missing and
/// undefined points keep their place in the set with weight 0; a "preview" point is
/// still being placed and counts as missing too.
Landmark controlPoint(const nlohmann::json& point, const PointListFrame& frame, const std::string& origin,
                      std::string at) {
  if (!point.is_object()) fail(origin, at, "is not an object");
  Landmark landmark;
  landmark.name = stringMember(point, "label", stringMember(point, "id", "", origin, at), origin, at);
  if (landmark.name.empty()) fail(origin, at, "has neither a label nor an id");
  text::checkPlainName(landmark.name, "landmark name", origin, 0);
  at += fmt::format(" ('{}')", landmark.name);
  const std::string status = stringMember(point, "positionStatus", "defined", origin, at);
  if (status != "defined" && status != "preview" && status != "missing" && status != "undefined") {
    fail(origin, at, fmt::format("unknown positionStatus '{}'", status));
  }
  const bool missing = status != "defined";
  landmark.weight = missing ? 0.0 : 1.0;
  const auto position = point.find("position");
  if (position == point.end()) {
    if (!missing) fail(origin, at, "a defined control point has no position");
    landmark.position.setConstant(std::numeric_limits<double>::quiet_NaN());
  } else {
    if (!position->is_array() || position->size() != 3) {
      fail(origin, at, fmt::format("position must be [x, y, z], not {}", position->dump()));
    }
    for (int k = 0; k < 3; ++k) {
      const nlohmann::json& value = (*position)[static_cast<std::size_t>(k)];
      if (!value.is_number() || !std::isfinite(value.get<double>())) {
        fail(origin, at, fmt::format("position[{}] is not a finite number: {}", k, value.dump()));
      }
      landmark.position(k) = frame.to_lps(k) * frame.to_mm * value.get<double>();
    }
  }
  const std::string description = stringMember(point, "description", "", origin, at);
  if (!description.empty()) landmark.extra.emplace_back("description", description);
  return landmark;
}

}  // namespace

LandmarkSet parseSlicerJson(std::string_view text, const std::string& origin, std::optional<LengthUnit> declared_unit) {
  const nlohmann::json root = parseJsonInput(text, origin);
  if (!root.is_object() || !root.contains("markups") || !root["markups"].is_array()) {
    throw ParseError(origin, 0, "not a Slicer markups file: no \"markups\" array at the top level");
  }
  LandmarkSet set;
  set.origin = origin;
  std::unordered_map<std::string, std::size_t> seen;
  std::size_t point_lists = 0;
  std::optional<LengthUnit> file_unit;
  const nlohmann::json& markups = root["markups"];
  for (std::size_t m = 0; m < markups.size(); ++m) {
    const nlohmann::json& markup = markups[m];
    const std::string where = fmt::format("markups[{}]", m);
    if (!markup.is_object()) fail(origin, where, "is not an object");
    const std::string type = stringMember(markup, "type", "", origin, where);
    if (type != "Fiducial" && type != "PointList") continue;  // lines, curves, planes: not landmarks
    ++point_lists;
    const PointListFrame frame = pointListFrame(markup, origin, where, declared_unit, file_unit, set);
    const auto points = markup.find("controlPoints");
    if (points == markup.end()) continue;
    if (!points->is_array()) fail(origin, where, "controlPoints is not an array");
    for (std::size_t p = 0; p < points->size(); ++p) {
      const std::string at = fmt::format("{}.controlPoints[{}]", where, p);
      Landmark landmark = controlPoint((*points)[p], frame, origin, at);
      if (seen.count(landmark.name) != 0) {
        fail(origin, fmt::format("{} ('{}')", at, landmark.name), fmt::format("duplicate landmark label '{}'", landmark.name));
      }
      seen.emplace(landmark.name, p);
      set.landmarks.push_back(std::move(landmark));
    }
  }
  if (point_lists == 0) throw ParseError(origin, 0, "the file holds no point list (markups of type \"Fiducial\")");
  return set;
}

std::string formatSlicerJson(const LandmarkSet& set, LengthUnit unit) {
  nlohmann::json points = nlohmann::json::array();
  std::size_t id = 1;
  for (const Landmark& landmark : set.landmarks) {
    nlohmann::json point = {{"id", std::to_string(id++)}, {"label", landmark.name}};
    for (const auto& [key, value] : landmark.extra) {
      if (key == "description") point["description"] = value;
    }
    if (landmark.position.allFinite()) {
      const Eigen::Vector3d p = landmark.position / millimetresPer(unit);
      point["position"] = {p.x(), p.y(), p.z()};
    }
    point["positionStatus"] = landmark.weight > 0.0 ? "defined" : "missing";
    points.push_back(point);
  }
  const nlohmann::json root = {{"@schema", kSchema},
                               {"markups",
                                {{{"type", "Fiducial"},
                                  {"coordinateSystem", "LPS"},
                                  {"coordinateUnits", std::string(unitName(unit))},
                                  {"controlPoints", points}}}}};
  return root.dump(4, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace osteoscale
