// MeshLab picked points (.pp), XML:
//   <!DOCTYPE PickedPoints>
//   <PickedPoints>
//    <DocumentData> ... </DocumentData>
//    <point x="1" y="2" z="3" active="1" name="medial_malleolus"/>
//   </PickedPoints>
// active="0" marks a point the user switched off: it is kept with weight 0.
// The file states no unit: it is in the mesh's unit (declared, else mm).

#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"

#include "csv_fields.h"

#include <fmt/format.h>
#include <pugixml.hpp>

#include <sstream>
#include <cmath>

namespace osteoscale {

using namespace landmarks_detail;

LandmarkSet parseMeshLabPp(std::string_view text, const std::string& origin, std::optional<LengthUnit> declared_unit) {
  pugi::xml_document document;
  const pugi::xml_parse_result parsed = document.load_buffer(text.data(), text.size(), pugi::parse_default | pugi::parse_doctype);
  if (!parsed) {
    throw ParseError(origin, lineOfOffset(text, static_cast<std::size_t>(parsed.offset)),
                     fmt::format("not valid XML: {}", parsed.description()));
  }
  const pugi::xml_node root = document.child("PickedPoints");
  if (!root) throw ParseError(origin, 0, "not a MeshLab picked-points file: no <PickedPoints> element");
  LandmarkSet set;
  set.origin = origin;
  set.file_unit = resolveUnit(std::nullopt, declared_unit, origin, 0);
  const double to_mm = millimetresPer(set.file_unit);
  UniqueNames seen;
  for (const pugi::xml_node point : root.children("point")) {
    const std::size_t line = lineOfOffset(text, static_cast<std::size_t>(point.offset_debug()));
    Landmark landmark;
    landmark.name = point.attribute("name").as_string();
    for (int k = 0; k < 3; ++k) {
      const char* axis = k == 0 ? "x" : (k == 1 ? "y" : "z");
      const pugi::xml_attribute attribute = point.attribute(axis);
      if (!attribute) {
        throw ParseError(origin, line, fmt::format("point '{}' has no {} attribute", landmark.name, axis));
      }
      landmark.position(k) = to_mm * parseNumber(attribute.value(), axis, "landmark '" + landmark.name + "'", origin, line);
    }
    const pugi::xml_attribute active = point.attribute("active");
    if (active) {
      const std::string value = active.value();
      if (value != "0" && value != "1") {
        throw ParseError(origin, line, fmt::format("point '{}': active must be 0 or 1, not '{}'", landmark.name, value));
      }
      landmark.weight = value == "0" ? 0.0 : 1.0;
    }
    appendUnique(set, std::move(landmark), origin, line, seen);
  }
  seen.check(set, origin);
  return set;
}

std::string formatMeshLabPp(const LandmarkSet& set, LengthUnit unit) {
  pugi::xml_document document;
  document.append_child(pugi::node_doctype).set_value("PickedPoints");
  pugi::xml_node root = document.append_child("PickedPoints");
  pugi::xml_node data = root.append_child("DocumentData");
  data.append_child("User").append_attribute("name") = "osteoscale";
  data.append_child("DataFileName").append_attribute("name") = "";
  data.append_child("templateName").append_attribute("name") = "";
  const double mm_per_unit = millimetresPer(unit);
  for (const Landmark& landmark : set.landmarks) {
    pugi::xml_node point = root.append_child("point");
    // A missing landmark without coordinates has nothing MeshLab could show; it is
    // kept as an inactive point at the origin.
    const Eigen::Vector3d p = landmark.position.allFinite() ? Eigen::Vector3d(landmark.position / mm_per_unit)
                                                            : Eigen::Vector3d::Zero();
    point.append_attribute("x") = fmt::format("{:.17g}", p.x()).c_str();
    point.append_attribute("y") = fmt::format("{:.17g}", p.y()).c_str();
    point.append_attribute("z") = fmt::format("{:.17g}", p.z()).c_str();
    point.append_attribute("active") = landmark.weight > 0.0 ? "1" : "0";
    point.append_attribute("name") = landmark.name.c_str();
  }
  std::ostringstream out;
  document.save(out, " ", pugi::format_default, pugi::encoding_utf8);
  return out.str();
}

}  // namespace osteoscale
