// A model's joints, inertial properties and muscle parameters, read from its element
// tree on demand (kinematics.h). OpenSim 4.x keeps its joints in <JointSet> with their
// offset frames inside them; 3.x keeps each inside its child <Body>, with the offsets as
// location_in_parent and location.

#include "osteoscale/opensim/kinematics.h"

#include "osim_xml.h"
#include "osteoscale/core/text_fields.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <set>
#include <sstream>

namespace osteoscale {

namespace {

using osim_detail::lastComponent;
using osim_detail::Reader;

/// The function of a transform axis (osim_detail::transformAxisFunction()).
OsimFunction axisFunction(const Reader& reader, const pugi::xml_node& axis, const std::string& what) {
  if (const pugi::xml_node function = osim_detail::transformAxisFunction(axis)) {
    return osim_detail::parseFunctionElement(reader, function, what);
  }
  OsimFunction zero;  // OpenSim's default: an axis without a function does not move
  zero.type = "Constant";
  zero.y = {0.0};
  return zero;
}

std::vector<OsimTransformAxis> spatialTransform(const Reader& reader, const pugi::xml_node& joint,
                                                const std::string& what) {
  std::vector<OsimTransformAxis> axes;
  for (const pugi::xml_node node : joint.child("SpatialTransform").children("TransformAxis")) {
    OsimTransformAxis axis;
    axis.name = node.attribute("name").value();
    axis.rotation = axis.name.rfind("rotation", 0) == 0;
    const std::string axis_what = fmt::format("{}, transform axis '{}'", what, text::printable(axis.name));
    std::istringstream names(node.child_value("coordinates"));
    std::vector<std::string> coordinates;
    for (std::string name; names >> name;) coordinates.push_back(name);
    if (coordinates.size() > 1) {
      reader.fail(node, fmt::format("{}: a function of {} coordinates cannot be evaluated (one at most)", axis_what,
                                    coordinates.size()));
    }
    if (!coordinates.empty()) axis.coordinate = coordinates.front();
    axis.axis = reader.vector3(node, "axis", axis_what);
    if (!(axis.axis.norm() > 0.0)) reader.fail(node, fmt::format("{}: its <axis> is zero", axis_what));
    axis.axis.normalize();
    axis.function = axisFunction(reader, node, axis_what);
    axes.push_back(std::move(axis));
  }
  if (axes.size() != 6) {
    reader.fail(joint, fmt::format("{}: a CustomJoint's SpatialTransform needs 6 TransformAxis, it has {}", what,
                                   axes.size()));
  }
  return axes;
}

/// A 4.x joint's frame: one of its <frames> by name, or a body by its path.
OsimFrame frameOf(const Reader& reader, const pugi::xml_node& joint, const char* socket,
                  const std::set<std::string>& bodies, const std::string& what) {
  const pugi::xml_node node = joint.child(socket);
  if (!node) reader.fail(joint, fmt::format("{}: no <{}>", what, socket));
  const std::string name = lastComponent(node.child_value());
  for (const pugi::xml_node offset : joint.child("frames").children("PhysicalOffsetFrame")) {
    if (name != offset.attribute("name").value()) continue;
    OsimFrame frame;
    frame.name = name;
    frame.offset = true;
    frame.line = reader.lineOf(offset);
    frame.body = lastComponent(offset.child_value("socket_parent"));
    const std::string frame_what = fmt::format("{}, frame '{}'", what, text::printable(name));
    if (bodies.count(frame.body) == 0) {
      reader.fail(offset, fmt::format("{}: its socket_parent '{}' names no body of the model", frame_what,
                                      text::printable(frame.body)));
    }
    if (offset.child("translation")) frame.translation = reader.vector3(offset, "translation", frame_what);
    if (offset.child("orientation")) frame.orientation = reader.vector3(offset, "orientation", frame_what);
    return frame;
  }
  if (bodies.count(name) == 0) {
    reader.fail(node, fmt::format("{}: <{}> '{}' names neither one of its frames nor a body", what, socket,
                                  text::printable(name)));
  }
  OsimFrame frame;
  frame.name = name;
  frame.body = name;
  frame.line = reader.lineOf(node);
  return frame;
}

OsimFrame oldFrame(const Reader& reader, const pugi::xml_node& joint, const std::string& body, const char* location,
                   const char* orientation, const std::string& what) {
  OsimFrame frame;
  frame.name = body;
  frame.body = body;
  frame.offset = true;
  frame.line = reader.lineOf(joint);
  if (joint.child(location)) frame.translation = reader.vector3(joint, location, what);
  if (joint.child(orientation)) frame.orientation = reader.vector3(joint, orientation, what);
  return frame;
}

/// Whether @p coordinate turns @p joint, as OpenSim sets a coordinate's motion type: from
/// the kind of the first transform axis of a CustomJoint that it drives, from the joint's
/// kind otherwise (a slider translates; a free or planar joint's translations are named
/// after its rotations).
bool turnsItsJoint(const OsimJoint& joint, std::size_t index) {
  if (joint.type == "CustomJoint") {
    for (const OsimTransformAxis& axis : joint.spatial_transform) {
      if (axis.coordinate == joint.coordinates[index]) return axis.rotation;
    }
    return true;
  }
  if (joint.type == "SliderJoint") return false;
  if (joint.type == "FreeJoint") return index < 3;
  if (joint.type == "PlanarJoint") return index == 0;
  return true;
}

OsimCoordinate readCoordinate(const Reader& reader, const pugi::xml_node& node, const std::string& joint) {
  OsimCoordinate coordinate;
  coordinate.name = node.attribute("name").value();
  coordinate.joint = joint;
  coordinate.line = reader.lineOf(node);
  const std::string what = fmt::format("coordinate '{}'", text::printable(coordinate.name));
  coordinate.default_value = reader.numberOr(node, "default_value", 0.0, what);
  if (node.child("range")) {
    const std::vector<double> range = reader.numbersOf(node, "range", 2, what);
    coordinate.range = {range[0], range[1]};
  }
  const std::string locked(text::trim(node.child_value(node.child("locked") ? "locked" : "default_locked")));
  coordinate.locked = locked == "true";
  return coordinate;
}

OsimJoint readJoint(const Reader& reader, const pugi::xml_node& node, const std::set<std::string>& bodies,
                    const std::string& old_child_body, std::vector<OsimCoordinate>& coordinates) {
  OsimJoint joint;
  joint.name = node.attribute("name").value();
  joint.type = node.name();
  joint.line = reader.lineOf(node);
  const std::string what = fmt::format("joint '{}' ({})", text::printable(joint.name), joint.type);
  if (old_child_body.empty()) {
    joint.parent = frameOf(reader, node, "socket_parent_frame", bodies, what);
    joint.child = frameOf(reader, node, "socket_child_frame", bodies, what);
  } else {  // OpenSim 3.x
    const std::string parent = std::string(text::trim(node.child_value("parent_body")));
    if (bodies.count(parent) == 0) {
      reader.fail(node, fmt::format("{}: parent_body '{}' names no body of the model", what, text::printable(parent)));
    }
    joint.parent = oldFrame(reader, node, parent, "location_in_parent", "orientation_in_parent", what);
    joint.child = oldFrame(reader, node, old_child_body, "location", "orientation", what);
  }
  const pugi::xml_node coordinate_list =
      old_child_body.empty() ? node.child("coordinates") : node.child("CoordinateSet").child("objects");
  const std::size_t first = coordinates.size();
  for (const pugi::xml_node c : coordinate_list.children("Coordinate")) {
    coordinates.push_back(readCoordinate(reader, c, joint.name));
    joint.coordinates.push_back(coordinates.back().name);
  }
  if (joint.type == "CustomJoint") joint.spatial_transform = spatialTransform(reader, node, what);
  for (std::size_t k = 0; k < joint.coordinates.size(); ++k) coordinates[first + k].rotational = turnsItsJoint(joint, k);
  return joint;
}

OsimInertial readInertial(const Reader& reader, const pugi::xml_node& body, const std::string& name) {
  const std::string what = fmt::format("body '{}'", name);
  OsimInertial inertial;
  inertial.line = reader.lineOf(body);
  inertial.mass = reader.numberOr(body, "mass", 0.0, what);
  if (!(inertial.mass >= 0.0)) reader.fail(body.child("mass"), fmt::format("{}: mass {} is negative", what, inertial.mass));
  if (body.child("mass_center")) inertial.mass_center = reader.vector3(body, "mass_center", what);
  if (body.child("inertia")) {  // 4.x: six numbers
    const std::vector<double> i = reader.numbersOf(body, "inertia", 6, what);
    std::copy(i.begin(), i.end(), inertial.inertia.begin());
  } else {  // 3.x: inertia_xx ... inertia_yz
    const char* names[] = {"inertia_xx", "inertia_yy", "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz"};
    for (int k = 0; k < 6; ++k) inertial.inertia[k] = reader.numberOr(body, names[k], 0.0, what);
  }
  return inertial;
}

OsimWrapObject readWrapObject(const Reader& reader, const pugi::xml_node& wrap, const std::string& body) {
  OsimWrapObject object;
  object.name = wrap.attribute("name").value();
  object.type = wrap.name();
  object.body = body;
  object.line = reader.lineOf(wrap);
  const std::string what = fmt::format("wrap object '{}' ({})", text::printable(object.name), object.type);
  if (wrap.child("translation")) object.translation = reader.vector3(wrap, "translation", what);
  if (wrap.child("xyz_body_rotation")) object.rotation = reader.vector3(wrap, "xyz_body_rotation", what);
  object.radius = reader.numberOr(wrap, "radius", 0.0, what);
  object.length = reader.numberOr(wrap, "length", 1.0, what);  // OpenSim's default cylinder length
  object.inner_radius = reader.numberOr(wrap, "inner_radius", 0.0, what);
  object.outer_radius = reader.numberOr(wrap, "outer_radius", 0.0, what);
  if (object.type == "WrapTorus" && !(object.inner_radius > 0.0 && object.outer_radius > object.inner_radius)) {
    reader.fail(wrap, fmt::format("{}: its inner_radius (the tube, {}) must be above 0 and below its outer_radius ({})",
                                  what, object.inner_radius, object.outer_radius));
  }
  if (wrap.child("dimensions")) object.dimensions = reader.vector3(wrap, "dimensions", what);
  if (object.type == "WrapEllipsoid" && !(object.dimensions.minCoeff() > 0.0)) {
    reader.fail(wrap, fmt::format("{}: its dimensions must be three semi-axes above 0", what));
  }
  if (wrap.child("quadrant")) object.quadrant = std::string(text::trim(wrap.child_value("quadrant")));
  if (wrap.child("active")) object.active = std::string(text::trim(wrap.child_value("active"))) != "false";
  if ((object.type == "WrapSphere" || object.type == "WrapCylinder") && !(object.radius > 0.0)) {
    reader.fail(wrap, fmt::format("{}: its radius must be above 0, not {}", what, object.radius));
  }
  return object;
}

}  // namespace

OsimMechanics readMechanics(const OsimModel& model) {
  const Reader reader(*model.source, model.origin);
  const pugi::xml_node model_node = model.document->child("OpenSimDocument").child("Model");
  std::set<std::string> bodies;
  for (const OsimBody& body : model.bodies) bodies.insert(body.name);
  bodies.insert("ground");
  OsimMechanics mechanics;
  for (const pugi::xml_node joint : osim_detail::jointElements(model_node)) {
    // A 3.x joint sits in <Body><Joint>, and its child is that body.
    const bool old = std::strcmp(joint.parent().name(), "Joint") == 0;
    mechanics.joints.push_back(readJoint(reader, joint, bodies,
                                         old ? joint.parent().parent().attribute("name").value() : std::string(),
                                         mechanics.coordinates));
  }
  for (const pugi::xml_node body : model_node.child("BodySet").child("objects").children("Body")) {
    const std::string name = body.attribute("name").value();
    if (name == "ground") continue;
    mechanics.inertial[name] = readInertial(reader, body, name);
    for (const pugi::xml_node wrap : body.child("WrapObjectSet").child("objects").children()) {
      if (wrap.type() != pugi::node_element) continue;
      mechanics.wrap_objects.push_back(readWrapObject(reader, wrap, name));
    }
  }
  for (const pugi::xml_node force : osim_detail::pathForces(model_node)) {
    const pugi::xml_node path = force.child("GeometryPath");
    const std::string name = force.attribute("name").value();
    OsimMuscleParameters& parameters = mechanics.muscles[name];
    const std::string what = fmt::format("muscle '{}'", name);
    if (force.child("optimal_fiber_length")) {
      parameters.optimal_fiber_length = reader.numbersOf(force, "optimal_fiber_length", 1, what)[0];
    }
    if (force.child("tendon_slack_length")) {
      parameters.tendon_slack_length = reader.numbersOf(force, "tendon_slack_length", 1, what)[0];
    }
    for (const pugi::xml_node wrap : path.child("PathWrapSet").child("objects").children("PathWrap")) {
      OsimPathWrap path_wrap;
      path_wrap.wrap_object = std::string(text::trim(wrap.child_value("wrap_object")));
      path_wrap.line = reader.lineOf(wrap);
      if (wrap.child("range")) {
        const std::vector<double> range = reader.numbersOf(wrap, "range", 2, what + ", PathWrap");
        path_wrap.first_point = static_cast<int>(range[0]);
        path_wrap.last_point = static_cast<int>(range[1]);
      }
      parameters.path_wraps.push_back(path_wrap);
    }
  }
  return mechanics;
}

}  // namespace osteoscale
