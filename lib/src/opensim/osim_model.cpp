// Reading OpenSim models from their element tree (docs/opensim.md). OpenSim 4.x names a
// point's frame by a component path in <socket_parent_frame>; 3.x names the body in
// <body>. Both are read; everything else a model holds is kept untouched in the document.

#include "osteoscale/opensim/opensim.h"

#include "osim_xml.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/core/text_fields.h"

#include <fmt/format.h>
#include <pugixml.hpp>

#include <algorithm>
#include <cstring>
#include <set>
#include <sstream>

namespace osteoscale {

namespace {

using osim_detail::lastComponent;
using osim_detail::parseFunction;
using osim_detail::Reader;

/// The body a point or marker is expressed in.
std::string frameBody(const Reader& reader, const pugi::xml_node& node, const std::set<std::string>& bodies,
                      const std::string& what) {
  std::string body;
  if (const pugi::xml_node socket = node.child("socket_parent_frame")) {
    body = lastComponent(socket.child_value());
  } else if (const pugi::xml_node old = node.child("body")) {  // OpenSim 3.x
    body = std::string(text::trim(old.child_value()));
  } else {
    reader.fail(node, fmt::format("{}: no frame (<socket_parent_frame> or <body>)", what));
  }
  if (bodies.count(body) == 0) {
    const pugi::xml_node at = node.child("socket_parent_frame") ? node.child("socket_parent_frame") : node.child("body");
    reader.fail(at, fmt::format("{}: frame '{}' names no body of the model (a frame other than a body, such as an "
                                "offset frame, is not supported)",
                                what, text::printable(at.child_value())));
  }
  return body;
}

/// The coordinate a 4.x socket (a path) or a 3.x element (a name) names.
std::string coordinateName(const pugi::xml_node& node, const char* socket, const char* old) {
  if (const pugi::xml_node s = node.child(socket)) return lastComponent(s.child_value());
  return std::string(text::trim(node.child(old).child_value()));
}

OsimPathPoint parsePathPoint(const Reader& reader, const pugi::xml_node& node, const std::set<std::string>& bodies,
                             const std::map<std::string, double>& defaults, const std::string& muscle) {
  OsimPathPoint p;
  p.type = node.name();
  p.name = node.attribute("name").value();
  p.line = reader.lineOf(node);
  const std::string what = fmt::format("muscle '{}', {} '{}'", text::printable(muscle), p.type, text::printable(p.name));
  p.body = frameBody(reader, node, bodies, what);
  if (p.type == "PathPoint") {
    p.location = reader.vector3(node, "location", what);
  } else if (p.type == "ConditionalPathPoint") {
    p.location = reader.vector3(node, "location", what);
    p.coordinate = coordinateName(node, "socket_coordinate", "coordinate");
    const std::vector<double> range = reader.numbersOf(node, "range", 2, what);
    p.range = {range[0], range[1]};
  } else if (p.type == "MovingPathPoint") {
    const char* functions[] = {"x_location", "y_location", "z_location"};
    const char* sockets[] = {"socket_x_coordinate", "socket_y_coordinate", "socket_z_coordinate"};
    const char* olds[] = {"x_coordinate", "y_coordinate", "z_coordinate"};
    for (int k = 0; k < 3; ++k) {
      const pugi::xml_node holder = node.child(functions[k]);
      if (!holder) reader.fail(node, fmt::format("{}: no <{}>", what, functions[k]));
      p.moving[k] = parseFunction(reader, holder, what);
      p.moving_coordinates[k] = coordinateName(node, sockets[k], olds[k]);
      const auto q = defaults.find(p.moving_coordinates[k]);
      p.location[k] = p.moving[k](q == defaults.end() ? 0.0 : q->second);
    }
  } else {
    reader.fail(node, fmt::format("muscle '{}': path point type '{}' is not supported (PathPoint, "
                                  "ConditionalPathPoint, MovingPathPoint)",
                                  text::printable(muscle), text::printable(p.type)));
  }
  return p;
}

std::vector<OsimGeometry> parseGeometry(const Reader& reader, const pugi::xml_node& body) {
  std::vector<OsimGeometry> geometry;
  // 4.x: <attached_geometry><Mesh><mesh_file>
  for (const pugi::xml_node mesh : body.child("attached_geometry").children("Mesh")) {
    OsimGeometry g;
    g.file = std::string(text::trim(mesh.child_value("mesh_file")));
    if (mesh.child("scale_factors")) g.scale_factors = reader.vector3(mesh, "scale_factors", "mesh " + g.file);
    if (!g.file.empty()) geometry.push_back(g);
  }
  // 3.x: <VisibleObject><geometry_files> (a list) or <GeometrySet> of <DisplayGeometry>.
  const pugi::xml_node visible = body.child("VisibleObject");
  std::istringstream files(visible.child_value("geometry_files"));
  for (std::string file; files >> file;) geometry.push_back({file, Eigen::Vector3d::Ones()});
  for (const pugi::xml_node display : visible.child("GeometrySet").child("objects").children("DisplayGeometry")) {
    OsimGeometry g;
    g.file = std::string(text::trim(display.child_value("geometry_file")));
    if (display.child("scale_factors")) g.scale_factors = reader.vector3(display, "scale_factors", "mesh " + g.file);
    if (!g.file.empty()) geometry.push_back(g);
  }
  return geometry;
}

}  // namespace

const OsimBody* OsimModel::body(std::string_view body_name) const {
  for (const OsimBody& b : bodies) {
    if (b.name == body_name) return &b;
  }
  return nullptr;
}

OsimModel parseOsimModel(std::string_view text, const std::string& origin) {
  auto document = std::make_shared<pugi::xml_document>();
  // Comments and the whitespace between elements are kept: the scaled model is written
  // from this tree and should differ from the input only in what was mapped.
  const pugi::xml_parse_result parsed =
      document->load_buffer(text.data(), text.size(), pugi::parse_full | pugi::parse_ws_pcdata);
  if (!parsed) {
    throw ParseError(origin, text::lineOfOffset(text, static_cast<std::size_t>(std::max<std::ptrdiff_t>(parsed.offset, 0))),
                     fmt::format("not a well-formed OpenSim model: {}", parsed.description()));
  }
  const Reader reader(text, origin);
  const pugi::xml_node root = document->child("OpenSimDocument");
  const pugi::xml_node model_node = root.child("Model");
  if (!root || !model_node) {
    throw ParseError(origin, 1, "not an OpenSim model: no <OpenSimDocument> with a <Model>");
  }
  OsimModel model;
  model.origin = origin;
  model.version = root.attribute("Version").as_int(0);
  model.name = model_node.attribute("name").value();

  std::set<std::string> body_names{"ground"};
  for (const pugi::xml_node body : model_node.child("BodySet").child("objects").children("Body")) {
    OsimBody b;
    b.name = body.attribute("name").value();
    text::checkPlainName(b.name, "body name", origin, reader.lineOf(body));
    if (!body_names.insert(b.name).second && b.name != "ground") {
      reader.fail(body, fmt::format("body '{}' is defined twice", b.name));
    }
    b.geometry = parseGeometry(reader, body);
    model.bodies.push_back(std::move(b));
  }
  if (const pugi::xml_node ground = model_node.child("Ground")) {
    model.bodies.push_back({ground.attribute("name").value(), parseGeometry(reader, ground)});
  }
  for (const pugi::xpath_node coordinate : model_node.select_nodes(".//Coordinate[@name]")) {
    const pugi::xml_node c = coordinate.node();
    const std::string name = c.attribute("name").value();
    model.coordinate_defaults[name] =
        c.child("default_value") ? reader.numbersOf(c, "default_value", 1, "coordinate '" + name + "'")[0] : 0.0;
  }

  std::set<std::string> muscle_names;
  for (const pugi::xml_node force : osim_detail::pathForces(model_node)) {
    OsimMuscle muscle;
    muscle.name = force.attribute("name").value();
    muscle.type = force.name();
    muscle.line = reader.lineOf(force);
    text::checkPlainName(muscle.name, "muscle name", origin, muscle.line);
    if (!muscle_names.insert(muscle.name).second) reader.fail(force, fmt::format("muscle '{}' is defined twice", muscle.name));
    for (const pugi::xml_node point : osim_detail::pathPointElements(force)) {
      muscle.points.push_back(parsePathPoint(reader, point, body_names, model.coordinate_defaults, muscle.name));
    }
    if (muscle.points.size() < 2) {
      reader.fail(force, fmt::format("muscle '{}' has {} path point(s); a path needs an origin and an insertion",
                                     muscle.name, muscle.points.size()));
    }
    model.muscles.push_back(std::move(muscle));
  }
  for (const pugi::xml_node marker : model_node.child("MarkerSet").child("objects").children("Marker")) {
    OsimMarker m;
    m.name = marker.attribute("name").value();
    m.line = reader.lineOf(marker);
    const std::string what = fmt::format("marker '{}'", text::printable(m.name));
    m.body = frameBody(reader, marker, body_names, what);
    m.location = reader.vector3(marker, "location", what);
    model.markers.push_back(std::move(m));
  }
  model.document = std::move(document);
  model.source = std::make_shared<const std::string>(text);
  return model;
}

OsimModel readOsimModel(const std::filesystem::path& path) { return parseOsimModel(readFile(path), path.string()); }

AtlasTable atlasFromModel(const OsimModel& model) {
  AtlasTable atlas;
  atlas.origin = model.origin;
  atlas.file_unit = LengthUnit::Metre;  // OpenSim's lengths are metres
  atlas.extra_columns = {"path_point_types"};
  const double to_mm = millimetresPer(LengthUnit::Metre);
  for (const OsimMuscle& muscle : model.muscles) {
    AtlasMuscle m;
    m.name = muscle.name;
    m.line = muscle.line;
    std::string types;
    for (std::size_t i = 0; i < muscle.points.size(); ++i) {
      const OsimPathPoint& p = muscle.points[i];
      const bool last = i + 1 == muscle.points.size();
      m.points.push_back({i == 0 ? "origin" : last ? "insertion" : fmt::format("via{}", i), p.body, to_mm * p.location});
      types += (types.empty() ? "" : " ") + p.type;
    }
    atlas.via_points = std::max(atlas.via_points, muscle.points.size() - 2);
    m.extra_values = {types};
    atlas.muscles.push_back(std::move(m));
  }
  for (const OsimBody& body : model.bodies) atlas.other_bodies.push_back(body.name);
  return atlas;
}

bool isOsimPath(const std::filesystem::path& path) { return text::lowercase(path.extension().string()) == ".osim"; }

AtlasTable readAtlas(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit) {
  if (!isOsimPath(path)) return readAtlasCsv(path, declared_unit);
  if (declared_unit && *declared_unit != LengthUnit::Metre) {
    throw ParseError(path.string(), 0,
                     fmt::format("OpenSim models are in metres, but {} was declared", unitName(*declared_unit)));
  }
  return atlasFromModel(readOsimModel(path));
}

std::filesystem::path findGeometryFile(const std::filesystem::path& model_path, const std::string& file) {
  const std::filesystem::path folder = model_path.parent_path();
  for (const std::filesystem::path& candidate : {folder / file, folder / "Geometry" / file}) {
    std::error_code error;
    if (std::filesystem::is_regular_file(candidate, error)) return candidate;
  }
  return {};
}

ModelGeometryCopies geometryBesideOutput(const OsimModel& model, const std::filesystem::path& model_path,
                                         const std::filesystem::path& output,
                                         const std::set<std::string>& replaced_bodies) {
  namespace fs = std::filesystem;
  ModelGeometryCopies copies;
  const fs::path folder = output.parent_path() / "Geometry";
  std::set<std::string> done;
  for (const OsimBody& body : model.bodies) {
    if (replaced_bodies.count(body.name) != 0) continue;
    for (const OsimGeometry& geometry : body.geometry) {
      if (!done.insert(geometry.file).second) continue;
      const fs::path found = findGeometryFile(model_path, geometry.file);
      if (found.empty()) {
        copies.warnings.emplace_back(
            WarningCode::OsimGeometryMissing,
            fmt::format("body '{}' names mesh '{}', which is neither beside {} nor in its Geometry folder: OpenSim "
                        "will show the body without it (put the file there and write the model again)",
                        body.name, text::printable(geometry.file), model_path.filename().string()));
        continue;
      }
      // OpenSim resolves a relative name against the model's folder, then its Geometry/;
      // an absolute one it finds where it is.
      const fs::path name(geometry.file);
      if (name.is_absolute()) continue;
      const bool plain = !name.has_parent_path() || std::find(name.begin(), name.end(), "..") != name.end();
      const fs::path target = plain ? folder / name.filename() : output.parent_path() / name;
      std::string bytes = readFile(found);
      std::error_code error;
      if (fs::exists(target, error)) {
        if (readFile(target) != bytes) {
          copies.warnings.emplace_back(
              WarningCode::OsimGeometryMissing,
              fmt::format("{} already holds another mesh named '{}', which OpenSim will show for body '{}': it is "
                          "kept (write the model into a folder of its own)",
                          folder.string(), geometry.file, body.name));
        }
        continue;
      }
      copies.files.emplace_back(target, std::move(bytes));
    }
  }
  return copies;
}

void writeModelOutputs(std::vector<std::pair<std::filesystem::path, std::string>> outputs,
                       const ModelGeometryCopies& geometry) {
  namespace fs = std::filesystem;
  std::vector<fs::path> made;
  for (const auto& [path, bytes] : geometry.files) {
    std::error_code error;
    if (!fs::exists(path.parent_path(), error) && fs::create_directories(path.parent_path(), error)) {
      made.push_back(path.parent_path());
    }
    outputs.emplace_back(path, bytes);
  }
  try {
    writeFilesAtomically(outputs);
  } catch (...) {
    for (const fs::path& folder : made) {
      std::error_code error;
      fs::remove(folder, error);  // only when empty: nothing of the failed write is left
    }
    throw;
  }
}

}  // namespace osteoscale
