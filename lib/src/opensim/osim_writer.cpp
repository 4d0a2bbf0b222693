// The scaled model: the input's element tree with the locations on fitted bodies mapped
// (docs/opensim.md, "Writing").

#include "osteoscale/core/error.h"
#include "osteoscale/opensim/opensim.h"

#include "osim_xml.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <pugixml.hpp>

#include <algorithm>
#include <cstring>
#include <optional>
#include <set>
#include <sstream>

namespace osteoscale {

namespace {

using osim_detail::fullPrecision;
using osim_detail::setText;

const double kMmPerMetre = millimetresPer(LengthUnit::Metre);

/// OpenSim's metres through the fit, which works in mm.
Eigen::Vector3d mapMetres(const BoneMapping& bone, const Eigen::Vector3d& metres) {
  return bone.apply(Eigen::Vector3d(kMmPerMetre * metres)) / kMmPerMetre;
}

struct PathNodes {
  const OsimMuscle* parsed = nullptr;
  std::vector<pugi::xml_node> points;
};

/// The elements of the copied tree that the scaling rewrites, found once.
struct ModelNodes {
  pugi::xml_node model;
  std::map<std::string, PathNodes> paths;  ///< per muscle, its path points in the parser's order
  std::map<std::string, pugi::xml_node> markers;
};

ModelNodes modelNodes(pugi::xml_document& document, const OsimModel& model) {
  ModelNodes nodes;
  nodes.model = document.child("OpenSimDocument").child("Model");
  std::size_t next_muscle = 0;
  for (pugi::xml_node force : nodes.model.child("ForceSet").child("objects").children()) {
    const pugi::xml_node path = force.child("GeometryPath");
    if (force.type() != pugi::node_element || !path) continue;
    PathNodes& muscle = nodes.paths[force.attribute("name").value()];
    muscle.parsed = &model.muscles.at(next_muscle++);
    for (pugi::xml_node point : path.child("PathPointSet").child("objects").children()) {
      if (point.type() == pugi::node_element) muscle.points.push_back(point);
    }
  }
  std::size_t marker_index = 0;
  for (pugi::xml_node marker : nodes.model.child("MarkerSet").child("objects").children("Marker")) {
    nodes.markers[model.markers.at(marker_index++).name] = marker;
  }
  return nodes;
}

/// The muscle whose point @p i takes @p muscle's mapped point @p i on a mirrored body: the
/// same point of the other side's muscle, which must follow the same path.
/// @throws InvalidArgumentError when the model has no such muscle, or its path differs
std::string counterpartMuscle(const OsimModel& model, const ModelNodes& nodes, const OsimMuscle& muscle, std::size_t i,
                              const ScaledModelOptions& options) {
  const OsimPathPoint& point = muscle.points[i];
  const std::string target_muscle = options.side_labels.swap(muscle.name);
  const std::string target_body = options.side_labels.swap(point.body);
  const auto partner = nodes.paths.find(target_muscle);
  if (target_muscle == muscle.name || partner == nodes.paths.end()) {
    throw InvalidArgumentError(fmt::format(
        "{}: body '{}' is mirrored, but the model has no counterpart muscle '{}' for '{}' to take its mapped "
        "points; scale the model's other side, or give --side-labels",
        model.origin, point.body, target_muscle, muscle.name));
  }
  const OsimMuscle& other = *partner->second.parsed;
  if (other.points.size() != muscle.points.size() || other.points[i].body != target_body) {
    throw InvalidArgumentError(fmt::format(
        "{}: muscle '{}' (counterpart of '{}' on the mirrored body '{}') has another path: point {} is on '{}', "
        "not '{}'",
        model.origin, target_muscle, muscle.name, point.body, i + 1,
        i < other.points.size() ? other.points[i].body : std::string("(none)"), target_body));
  }
  return target_muscle;
}

/// Every path point on a fitted body, mapped; on a mirrored body, written onto the
/// counterpart muscle's point. @return the mirrored bodies
std::set<std::string> mapPathPoints(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                                    const ScaledModelOptions& options, const ModelNodes& nodes, ScaledModel& result) {
  std::set<std::string> mirrored_bodies;
  for (const OsimMuscle& muscle : model.muscles) {
    for (std::size_t i = 0; i < muscle.points.size(); ++i) {
      const OsimPathPoint& point = muscle.points[i];
      const auto bone = bones.find(point.body);
      if (bone == bones.end()) continue;
      const BoneMapping& mapping = bone->second;
      std::string target_muscle = muscle.name;
      if (mapping.mirrored) {
        target_muscle = counterpartMuscle(model, nodes, muscle, i, options);
        mirrored_bodies.insert(point.body);
      }
      pugi::xml_node node = nodes.paths.at(target_muscle).points[i];
      const std::string what = fmt::format("{}: muscle '{}', point '{}'", model.origin, target_muscle,
                                           node.attribute("name").value());
      if (point.type == "MovingPathPoint") {
        osim_detail::mapMovingPoint(
            node, point, [&](const Eigen::Vector3d& x) { return mapMetres(mapping, x); }, mapping.linearPart(), what,
            result.notes);
        ++result.moving_points;
      } else {
        const Eigen::Vector3d mapped = mapMetres(mapping, point.location);
        setText(node.child("location"), fullPrecision(mapped.data(), 3));
      }
      ++result.mapped_points;
    }
  }
  return mirrored_bodies;
}

/// @p name with an L or R prefix swapped, as full-body models name markers (LHJC, RTH1):
/// an upper-case L or R before an upper-case letter or a digit. Empty when it has none.
std::string swappedSidePrefix(const std::string& name) {
  if (name.size() < 2 || (name[0] != 'L' && name[0] != 'R')) return {};
  const char next = name[1];
  if (!((next >= 'A' && next <= 'Z') || (next >= '0' && next <= '9'))) return {};
  return (name[0] == 'L' ? "R" : "L") + name.substr(1);
}

/// The other side's marker of @p marker, on @p counterpart_body: by side tokens
/// (R.Knee.Lat and L.Knee.Lat), then by an L or R prefix (LHJC and RHJC), then by place,
/// the counterpart body's marker within 10 mm of @p marker's location mirrored across its
/// body's sagittal plane (z -> -z, OpenSim's left-right reflection).
std::optional<std::string> counterpartMarker(const OsimModel& model, const OsimMarker& marker,
                                             const std::string& counterpart_body, const ScaledModelOptions& options) {
  const auto on_counterpart = [&](const std::string& name) {
    return std::any_of(model.markers.begin(), model.markers.end(),
                       [&](const OsimMarker& m) { return m.name == name && m.body == counterpart_body; });
  };
  for (const std::string& name : {options.side_labels.swap(marker.name), swappedSidePrefix(marker.name)}) {
    if (!name.empty() && name != marker.name && on_counterpart(name)) return name;
  }
  const Eigen::Vector3d mirrored(marker.location.x(), marker.location.y(), -marker.location.z());
  const OsimMarker* nearest = nullptr;
  for (const OsimMarker& m : model.markers) {
    if (m.body != counterpart_body) continue;
    if (nearest == nullptr || (m.location - mirrored).norm() < (nearest->location - mirrored).norm()) nearest = &m;
  }
  constexpr double kSameMarkerMetres = 0.010;
  if (nearest != nullptr && (nearest->location - mirrored).norm() <= kSameMarkerMetres) return nearest->name;
  return std::nullopt;
}

/// Moves the marker element @p node onto @p body (OpenSim 4's socket, or 3.x's <body>).
void setMarkerBody(pugi::xml_node node, const std::string& body) {
  if (pugi::xml_node socket = node.child("socket_parent_frame")) {
    const std::string path = socket.child_value();
    const std::size_t slash = path.find_last_of('/');
    setText(socket, (slash == std::string::npos ? std::string() : path.substr(0, slash + 1)) + body);
  } else {
    setText(node.child("body"), body);
  }
}

/// Every marker on a fitted body, mapped. On a mirrored body each goes with its body onto
/// the other side: onto its counterpart marker (counterpartMarker()), or, where the model
/// has none, itself moved onto the counterpart body, with a note.
void mapMarkers(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                const ScaledModelOptions& options, const ModelNodes& nodes, ScaledModel& result) {
  for (const OsimMarker& marker : model.markers) {
    const auto bone = bones.find(marker.body);
    if (bone == bones.end()) continue;
    std::string target = marker.name;
    const Eigen::Vector3d mapped = mapMetres(bone->second, marker.location);
    if (bone->second.mirrored) {
      const std::string counterpart_body = options.side_labels.swap(marker.body);
      const std::optional<std::string> counterpart = counterpartMarker(model, marker, counterpart_body, options);
      if (counterpart) {
        target = *counterpart;
      } else {
        setMarkerBody(nodes.markers.at(marker.name), counterpart_body);
        result.notes.push_back(fmt::format(
            "marker '{}' has no counterpart on '{}' (by side tokens, an L/R prefix or a mirrored place within 10 mm): "
            "it is moved onto '{}' itself",
            marker.name, counterpart_body, counterpart_body));
      }
    }
    setText(nodes.markers.at(target).child("location"), fullPrecision(mapped.data(), 3));
    ++result.mapped_points;
  }
}

/// The fitted bodies (or their counterparts) name the mapped meshes in their geometry.
void nameMappedGeometry(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                        const ScaledModelOptions& options, const ModelNodes& nodes) {
  for (const auto& [body, files] : options.geometry) {
    const auto bone = bones.find(body);
    const bool mirrored = bone != bones.end() && bone->second.mirrored;
    const std::string target = mirrored ? options.side_labels.swap(body) : body;
    pugi::xml_node body_node =
        nodes.model.child("BodySet").child("objects").find_child_by_attribute("Body", "name", target.c_str());
    if (!body_node) {
      throw InvalidArgumentError(fmt::format("{}: no body '{}' to attach the mapped geometry of '{}' to", model.origin,
                                             target, body));
    }
    std::vector<pugi::xml_node> file_nodes;
    for (pugi::xml_node mesh : body_node.child("attached_geometry").children("Mesh")) {
      file_nodes.push_back(mesh.child("mesh_file"));
    }
    for (pugi::xml_node display :
         body_node.child("VisibleObject").child("GeometrySet").child("objects").children("DisplayGeometry")) {
      file_nodes.push_back(display.child("geometry_file"));
    }
    if (file_nodes.empty() && body_node.child("VisibleObject").child("geometry_files")) {
      setText(body_node.child("VisibleObject").child("geometry_files"), fmt::format("{}", fmt::join(files, " ")));
      continue;
    }
    if (file_nodes.size() != files.size()) {
      throw InvalidArgumentError(fmt::format("{}: body '{}' has {} mesh(es), but {} mapped mesh(es) were given",
                                             model.origin, target, file_nodes.size(), files.size()));
    }
    for (std::size_t i = 0; i < files.size(); ++i) setText(file_nodes[i], files[i]);
  }
}

}  // namespace

ScaledModel scaleModel(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                       const ScaledModelOptions& options) {
  ScaledModel result;
  pugi::xml_document document;
  document.reset(*model.document);
  const ModelNodes nodes = modelNodes(document, model);
  const std::set<std::string> mirrored_bodies = mapPathPoints(model, bones, options, nodes, result);
  mapMarkers(model, bones, options, nodes, result);
  nameMappedGeometry(model, bones, options, nodes);
  for (const std::string& body : mirrored_bodies) {
    result.notes.push_back(fmt::format("body '{}' is mirrored: its mapped points were written onto the counterpart "
                                       "muscles' points on '{}'; '{}' itself is as it was",
                                       body, options.side_labels.swap(body), body));
  }
  result.text = osim_detail::documentText(document);
  return result;
}

}  // namespace osteoscale
