// A model scaled as OpenSim's Scale Tool scales it (scale_tool.h; docs/opensim.md,
// "Scaling a model"): locations through their body's scaling, then each muscle's fibre
// and tendon slack lengths by its length ratio in the default pose, then the masses.

#include "osteoscale/opensim/scale_tool.h"

#include "osim_xml.h"
#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/core/text_fields.h"

#include <fmt/format.h>
#include <pugixml.hpp>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <cstdlib>
#include <cstring>

namespace osteoscale {

namespace {

using osim_detail::firstElement;
using osim_detail::fullPrecision;
using osim_detail::setText;

const BodyScaling* scalingOf(const ModelScalingOptions& options, const std::string& body) {
  const auto found = options.bodies.find(body);
  return found == options.bodies.end() ? nullptr : &found->second;
}

void writeVector(pugi::xml_node element, const Eigen::Vector3d& v) { setText(element, fullPrecision(v.data(), 3)); }

Eigen::Vector3d readVector(const pugi::xml_node& element) {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  std::istringstream in(element.child_value());
  in >> v.x() >> v.y() >> v.z();
  return v;
}

/// Locations on a scaled body, in the parsed model's order: path points (a moving point's
/// functions multiplied by its axis factors, or mapped on its knots) and markers.
void scaleLocations(const OsimModel& model, const ModelScalingOptions& options, pugi::xml_node root,
                    ScaledMechanics& result) {
  std::size_t m = 0;
  for (const pugi::xml_node force : osim_detail::pathForces(root)) {
    const OsimMuscle& muscle = model.muscles.at(m++);
    std::size_t i = 0;
    for (pugi::xml_node node : osim_detail::pathPointElements(force)) {
      const OsimPathPoint& point = muscle.points.at(i++);
      const BodyScaling* scaling = scalingOf(options, point.body);
      if (scaling == nullptr) continue;
      if (point.type != "MovingPathPoint") {
        writeVector(node.child("location"), scaling->apply(point.location));
      } else if (scaling->isAxisScale()) {
        const char* holders[] = {"x_location", "y_location", "z_location"};
        for (int k = 0; k < 3; ++k) {
          if (scaling->stretch(k, k) == 1.0) continue;  // nothing to multiply: the text stays as it was
          osim_detail::multiplyFunction(firstElement(node.child(holders[k])), scaling->stretch(k, k));
        }
      } else {
        osim_detail::mapMovingPoint(
            node, point, [&](const Eigen::Vector3d& x) { return scaling->apply(x); }, scaling->stretch,
            fmt::format("{}: muscle '{}', point '{}'", model.origin, muscle.name, point.name), result.notes);
      }
    }
  }
  std::size_t k = 0;
  for (pugi::xml_node marker : root.child("MarkerSet").child("objects").children("Marker")) {
    const OsimMarker& parsed = model.markers.at(k++);
    if (const BodyScaling* scaling = scalingOf(options, parsed.body)) {
      writeVector(marker.child("location"), scaling->apply(parsed.location));
    }
  }
}

/// A wrap object's size along its own axes (the rotation xyz_body_rotation of the body's).
void scaleWrapObject(pugi::xml_node wrap, const BodyScaling& scaling, const std::string& body,
                     ScaledMechanics& result) {
  const Eigen::Matrix3d axes = bodyFixedXYZ(readVector(wrap.child("xyz_body_rotation")));
  const double along_x = scaling.along(axes.col(0)), along_y = scaling.along(axes.col(1)),
               along_z = scaling.along(axes.col(2));
  const auto multiply = [&](const char* child, double factor) {
    if (pugi::xml_node element = wrap.child(child)) osim_detail::multiplyNumber(element, factor);
  };
  if (pugi::xml_node translation = wrap.child("translation")) writeVector(translation, scaling.apply(readVector(translation)));
  const std::string type = wrap.name();
  if (type == "WrapSphere") {
    multiply("radius", scaling.meanFactor());
  } else if (type == "WrapCylinder") {
    multiply("radius", 0.5 * (along_x + along_y));
    multiply("length", along_z);
  } else if (type == "WrapEllipsoid") {
    if (pugi::xml_node dimensions = wrap.child("dimensions")) {
      writeVector(dimensions, readVector(dimensions).cwiseProduct(Eigen::Vector3d(along_x, along_y, along_z)));
    }
  } else if (type == "WrapTorus") {
    multiply("inner_radius", 0.5 * (along_x + along_y));
    multiply("outer_radius", 0.5 * (along_x + along_y));
  } else {
    result.warnings.emplace_back(WarningCode::OsimWrapSizeUnscaled,
                                 fmt::format("wrap object '{}' on '{}' is a {}, whose size is not scaled",
                                             wrap.attribute("name").value(), body, type));
  }
}

/// A body's mass centre, geometry scale factors and wrap objects (its mass comes later).
void scaleBodies(const ModelScalingOptions& options, pugi::xml_node root, ScaledMechanics& result) {
  for (pugi::xml_node body : root.child("BodySet").child("objects").children("Body")) {
    const std::string name = body.attribute("name").value();
    const BodyScaling* scaling = scalingOf(options, name);
    if (scaling == nullptr) continue;
    if (pugi::xml_node centre = body.child("mass_center")) writeVector(centre, scaling->apply(readVector(centre)));
    if (scaling->isAxisScale()) {
      const Eigen::Vector3d factors = scaling->stretch.diagonal();
      std::vector<pugi::xml_node> scaled;
      for (pugi::xml_node mesh : body.child("attached_geometry").children("Mesh")) scaled.push_back(mesh.child("scale_factors"));
      scaled.push_back(body.child("VisibleObject").child("scale_factors"));
      for (pugi::xml_node display : body.child("VisibleObject").child("GeometrySet").child("objects").children()) {
        scaled.push_back(display.child("scale_factors"));
      }
      for (pugi::xml_node element : scaled) {
        if (element) writeVector(element, readVector(element).cwiseProduct(factors));
      }
    }
    for (pugi::xml_node wrap : body.child("WrapObjectSet").child("objects").children()) {
      if (wrap.type() == pugi::node_element) scaleWrapObject(wrap, *scaling, name, result);
    }
  }
}

/// Contact geometry (ContactSphere, ContactHalfSpace, ContactMesh, ...) fixed on a scaled
/// body: its location through the body's scaling, a sphere's radius by the mean factor,
/// as a wrap sphere's. 4.x names the frame in <socket_frame>, 3.x the body in <body>.
void scaleContactGeometry(const ModelScalingOptions& options, pugi::xml_node root) {
  for (pugi::xml_node contact : root.child("ContactGeometrySet").child("objects").children()) {
    if (contact.type() != pugi::node_element) continue;
    const std::string body = contact.child("socket_frame") ? osim_detail::lastComponent(contact.child_value("socket_frame"))
                                                           : std::string(text::trim(contact.child_value("body")));
    const BodyScaling* scaling = scalingOf(options, body);
    if (scaling == nullptr) continue;
    if (pugi::xml_node location = contact.child("location")) writeVector(location, scaling->apply(readVector(location)));
    if (pugi::xml_node radius = contact.child("radius")) osim_detail::multiplyNumber(radius, scaling->meanFactor());
  }
}

/// A CustomJoint's translations under a parent scaled by a map rather than by factors
/// (a fit's spline): the joint centre's path p(q) in the parent frame F is carried
/// through the map, p'(q) = R_F^T (map(t_F + R_F p(q)) - map(t_F)), sampled on the knots
/// of its functions and written back on them, each axis its component of p'. It needs
/// orthonormal translation axes, every varying one a spline of one same coordinate.
/// @return false, with nothing changed, when the joint is not of that kind
bool mapJointTranslations(const OsimJoint& joint, const BodyScaling& parent, const std::vector<pugi::xml_node>& functions) {
  std::vector<const OsimTransformAxis*> axes;
  for (const OsimTransformAxis& axis : joint.spatial_transform) {
    if (!axis.rotation) axes.push_back(&axis);
  }
  if (axes.size() != 3 || functions.size() != 3) return false;
  Eigen::Matrix3d basis;
  std::string coordinate;
  std::vector<double> knots;
  for (int i = 0; i < 3; ++i) {
    basis.col(i) = axes[i]->axis;
    const OsimFunction& f = axes[i]->function;
    if (!functions[i]) return false;
    if (f.type == "Constant") continue;
    if (f.type == "LinearFunction" || axes[i]->coordinate.empty()) return false;
    if (!coordinate.empty() && coordinate != axes[i]->coordinate) return false;
    coordinate = axes[i]->coordinate;
    knots.insert(knots.end(), f.x.begin(), f.x.end());
  }
  if (!(basis.transpose() * basis).isIdentity(1e-12)) return false;
  std::sort(knots.begin(), knots.end());
  knots.erase(std::unique(knots.begin(), knots.end()), knots.end());
  if (knots.empty()) knots.push_back(0.0);
  const Eigen::Matrix3d frame_axes = bodyFixedXYZ(joint.parent.orientation);
  const Eigen::Vector3d origin = parent.apply(joint.parent.translation);
  std::array<std::vector<double>, 3> values;
  for (double q : knots) {
    const Eigen::Vector3d p = basis * Eigen::Vector3d(axes[0]->function(q), axes[1]->function(q), axes[2]->function(q));
    const Eigen::Vector3d mapped =
        basis.transpose() * (frame_axes.transpose() * (parent.apply(joint.parent.translation + frame_axes * p) - origin));
    for (int i = 0; i < 3; ++i) values[i].push_back(mapped[i]);
  }
  for (int i = 0; i < 3; ++i) {
    pugi::xml_node old = functions[i];
    pugi::xml_node holder = old.parent();
    // An axis that was constant may now vary with the coordinate (the map mixes axes).
    pugi::xml_node axis_node = std::strcmp(holder.name(), "TransformAxis") == 0 ? holder : holder.parent();
    while (axis_node && std::strcmp(axis_node.name(), "TransformAxis") != 0) axis_node = axis_node.parent();
    if (axis_node && !coordinate.empty()) {
      pugi::xml_node coordinates = axis_node.child("coordinates");
      if (!coordinates) coordinates = axis_node.prepend_child("coordinates");
      setText(coordinates, coordinate);
    }
    if (std::strcmp(holder.name(), "function") == 0 && std::strcmp(holder.parent().name(), "MultiplierFunction") == 0) {
      old = holder.parent();  // replace the multiplier and what it holds
      holder = old.parent();
    }
    pugi::xml_node spline = holder.insert_child_before("SimmSpline", old);
    if (const pugi::xml_attribute name = old.attribute("name")) spline.append_attribute("name") = name.value();
    setText(spline.append_child("x"), fullPrecision(knots.data(), knots.size()));
    setText(spline.append_child("y"), fullPrecision(values[i].data(), values[i].size()));
    holder.remove_child(old);
  }
  return true;
}

/// Joint frames: each offset's translation by its body's scaling, and a CustomJoint's
/// translation functions by its parent body's stretch along the axis (the Scale Tool
/// scales the gait2392 knee's by the femur's factor), or, under a map, through it.
void scaleJoints(const OsimMechanics& mechanics, const ModelScalingOptions& options, pugi::xml_node root,
                 std::vector<std::string>& notes) {
  const std::vector<pugi::xml_node> elements = osim_detail::jointElements(root);
  for (std::size_t j = 0; j < elements.size(); ++j) {
    const OsimJoint& joint = mechanics.joints.at(j);
    pugi::xml_node node = elements[j];
    for (pugi::xml_node offset : node.child("frames").children("PhysicalOffsetFrame")) {
      const BodyScaling* scaling = scalingOf(options, osim_detail::lastComponent(offset.child_value("socket_parent")));
      if (scaling != nullptr && offset.child("translation")) {
        writeVector(offset.child("translation"), scaling->apply(readVector(offset.child("translation"))));
      }
    }
    const BodyScaling* parent = scalingOf(options, joint.parent.body);
    const BodyScaling* child = scalingOf(options, joint.child.body);
    if (node.child("location_in_parent") && parent != nullptr) {  // 3.x
      writeVector(node.child("location_in_parent"), parent->apply(joint.parent.translation));
    }
    if (node.child("location") && child != nullptr) writeVector(node.child("location"), child->apply(joint.child.translation));
    if (parent == nullptr || joint.type != "CustomJoint") continue;
    std::vector<pugi::xml_node> functions;  // the translation axes' function elements, in order
    for (pugi::xml_node axis : node.child("SpatialTransform").children("TransformAxis")) {
      if (std::strncmp(axis.attribute("name").value(), "translation", 11) == 0) functions.push_back(osim_detail::transformAxisFunction(axis));
    }
    if (!parent->isAxisScale() && mapJointTranslations(joint, *parent, functions)) continue;
    if (!parent->isAxisScale()) {
      notes.push_back(fmt::format("joint '{}': its translations are scaled by the parent's stretch at its origin, as "
                                  "they cannot be sampled on one coordinate's knots",
                                  joint.name));
    }
    const Eigen::Matrix3d frame_axes = bodyFixedXYZ(joint.parent.orientation);
    std::size_t t = 0;
    for (const OsimTransformAxis& parsed : joint.spatial_transform) {
      if (parsed.rotation) continue;
      const double factor = parent->along(frame_axes * parsed.axis);
      if (functions[t] && factor != 1.0) osim_detail::multiplyFunction(functions[t], factor);
      ++t;
    }
  }
}

/// The inertia about the mass centre after the body's mass is multiplied by
/// @p mass_factor and its size by @p stretch: the second moments J = tr(I)/2 - I carry
/// as J' = m U J U^T, and I' = tr(J') - J' (docs/opensim.md, "Masses and inertias").
std::array<double, 6> scaledInertia(const std::array<double, 6>& i, double mass_factor, const Eigen::Matrix3d& stretch) {
  Eigen::Matrix3d inertia;
  inertia << i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2];
  const Eigen::Matrix3d moments = 0.5 * inertia.trace() * Eigen::Matrix3d::Identity() - inertia;
  const Eigen::Matrix3d scaled_moments = mass_factor * stretch * moments * stretch.transpose();
  const Eigen::Matrix3d scaled = scaled_moments.trace() * Eigen::Matrix3d::Identity() - scaled_moments;
  return {scaled(0, 0), scaled(1, 1), scaled(2, 2), scaled(0, 1), scaled(0, 2), scaled(1, 2)};
}

/// OpenSim's Scale Tool's inertia under unequal axis factors @p s: the body taken for a
/// cylinder along its smallest principal moment (about the mass centre: that moment is
/// m r^2 / 2, either other m (L^2/12 + r^2/4)), its radius scaled by the two factors across
/// the axis and its length by the one along it; the products of inertia by s_i s_j. All is
/// then multiplied by @p mass_factor. Under equal factors, I m s^2, as scaledInertia() gives.
std::array<double, 6> scaleToolInertia(const std::array<double, 6>& i, double mass_factor, const Eigen::Vector3d& s) {
  const auto equal = [](double a, double b) { return std::abs(a - b) <= 1e-14 * std::max({1.0, std::abs(a), std::abs(b)}); };
  if (equal(s[0], s[1]) && equal(s[1], s[2])) return scaledInertia(i, mass_factor, s.asDiagonal());
  const int axis = i[0] <= i[1] ? (i[0] <= i[2] ? 0 : 2) : (i[1] <= i[2] ? 1 : 2);
  const int other = axis == 0 ? 1 : 0;
  // In units of the unscaled mass, which cancels: r^2 = 2 I_axis / m, L^2 = 12 (I_other - m r^2 / 4) / m.
  const double radius2 = std::max(0.0, 2.0 * i[axis]);
  const double length2 = std::max(0.0, 12.0 * (i[other] - 0.25 * radius2));
  const int a = (axis + 1) % 3, b = (axis + 2) % 3;
  const double scaled_radius2 = radius2 * s[a] * s[b];
  const double scaled_length2 = length2 * s[axis] * s[axis];
  std::array<double, 6> out{};
  for (int k = 0; k < 3; ++k) {
    out[k] = mass_factor * (k == axis ? 0.5 * scaled_radius2 : scaled_length2 / 12.0 + 0.25 * scaled_radius2);
  }
  out[3] = mass_factor * i[3] * s[0] * s[1];
  out[4] = mass_factor * i[4] * s[0] * s[2];
  out[5] = mass_factor * i[5] * s[1] * s[2];
  return out;
}

void scaleMasses(const OsimMechanics& mechanics, const ModelScalingOptions& options, pugi::xml_node root,
                 ScaledMechanics& result) {
  for (const auto& [body, inertial] : mechanics.inertial) result.model_mass_before += inertial.mass;
  if (options.subject_mass && !(result.model_mass_before > 0.0)) {
    throw InvalidArgumentError(fmt::format("a subject mass of {} kg was given, but the model's bodies have no mass",
                                           *options.subject_mass));
  }
  for (pugi::xml_node body : root.child("BodySet").child("objects").children("Body")) {
    const std::string name = body.attribute("name").value();
    const auto inertial = mechanics.inertial.find(name);
    if (inertial == mechanics.inertial.end()) continue;
    const BodyScaling* scaling = scalingOf(options, name);
    const Eigen::Matrix3d stretch = scaling == nullptr ? Eigen::Matrix3d::Identity()
                                    : scaling->whole_body_stretch.value_or(scaling->stretch);
    const double factor = options.subject_mass ? *options.subject_mass / result.model_mass_before
                          : scaling != nullptr ? stretch.determinant()
                                               : 1.0;
    const double mass = inertial->second.mass * factor;
    result.model_mass_after += mass;
    result.bodies.push_back({name, inertial->second.mass, mass});
    if (scaling == nullptr && factor == 1.0) continue;
    if (pugi::xml_node element = body.child("mass")) setText(element, fullPrecision(&mass, 1));
    const bool axis_factors = scaling != nullptr && scaling->isAxisScale();
    const bool scale_tool = options.inertia == InertiaRule::ScaleTool && axis_factors;
    if (axis_factors && options.inertia == InertiaRule::Stretch && !stretch.diagonal().isConstant(stretch(0, 0))) {
      // The two rules part only here; say so, since a lab comparing with its Scale Tool model will see it.
      result.notes.push_back(fmt::format(
          "body '{}' is scaled unequally ({:.6g}, {:.6g}, {:.6g}): its inertia follows its stretched mass "
          "distribution; OpenSim's Scale Tool takes the body for a cylinder instead (--inertia scale-tool)",
          name, stretch(0, 0), stretch(1, 1), stretch(2, 2)));
    }
    const std::array<double, 6> inertia = scale_tool
                                              ? scaleToolInertia(inertial->second.inertia, factor, stretch.diagonal())
                                              : scaledInertia(inertial->second.inertia, factor, stretch);
    if (pugi::xml_node six = body.child("inertia")) {
      setText(six, fullPrecision(inertia.data(), 6));
    } else {
      const char* names[] = {"inertia_xx", "inertia_yy", "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz"};
      for (int k = 0; k < 6; ++k) {
        if (pugi::xml_node component = body.child(names[k])) setText(component, fullPrecision(&inertia[k], 1));
      }
    }
  }
}

/// Each muscle's fibre and tendon slack lengths by its length ratio after to before.
void scaleMuscles(const OsimMechanics& mechanics, const std::vector<MusculotendonLength>& before,
                  const std::vector<MusculotendonLength>& after, pugi::xml_node root, ScaledMechanics& result) {
  std::map<std::string, std::vector<std::string>> unscaled;  // by reason, so that one cause is one warning
  std::size_t m = 0;
  for (pugi::xml_node force : osim_detail::pathForces(root)) {
    const MusculotendonLength& old_length = before.at(m);
    const MusculotendonLength& new_length = after.at(m++);
    const OsimMuscleParameters& parameters = mechanics.muscles.at(old_length.muscle);
    MuscleScaling muscle;
    muscle.muscle = old_length.muscle;
    muscle.length_before = old_length.length;
    muscle.length_after = new_length.length;
    muscle.optimal_fiber_length_before = muscle.optimal_fiber_length_after = parameters.optimal_fiber_length;
    muscle.tendon_slack_length_before = muscle.tendon_slack_length_after = parameters.tendon_slack_length;
    if (!old_length.unsupported.empty()) {
      muscle.reason = old_length.unsupported;
      unscaled[muscle.reason].push_back(muscle.muscle);
    } else if (!(old_length.length > 0.0)) {
      muscle.reason = "its length in the default pose is 0";
      unscaled[muscle.reason].push_back(muscle.muscle);
    } else if (new_length.length != old_length.length) {
      const double ratio = new_length.length / old_length.length;
      muscle.scaled = true;
      const auto rescale = [&](const char* child, std::optional<double>& value) {
        if (!value) return;
        value = *value * ratio;
        setText(force.child(child), fullPrecision(&*value, 1));
      };
      rescale("optimal_fiber_length", muscle.optimal_fiber_length_after);
      rescale("tendon_slack_length", muscle.tendon_slack_length_after);
    }
    result.muscles.push_back(std::move(muscle));
  }
  for (const auto& [reason, muscles] : unscaled) {
    result.warnings.emplace_back(
        WarningCode::OsimMuscleUnscaled,
        fmt::format("{} left unscaled: {}; {} optimal_fiber_length and tendon_slack_length are the generic model's",
                    muscles.size() == 1
                        ? fmt::format("muscle '{}' is", muscles.front())
                        : fmt::format("{} muscles ({}) are", muscles.size(), text::joinLimited(muscles, 6)),
                    reason, muscles.size() == 1 ? "its" : "their"));
  }
}

void checkOptions(const OsimModel& model, const ModelScalingOptions& options) {
  for (const auto& [body, scaling] : options.bodies) {
    if (model.body(body) == nullptr || body == "ground") {
      throw InvalidArgumentError(fmt::format("{}: no body '{}' to scale (the model's bodies: {})", model.origin, body,
                                             [&] {
                                               std::string names;
                                               for (const OsimBody& b : model.bodies) names += (names.empty() ? "" : ", ") + b.name;
                                               return names;
                                             }()));
    }
    // A stretch is symmetric positive-definite: positive factors along its principal axes.
    const Eigen::Matrix3d& u = scaling.stretch;
    const bool symmetric = u.allFinite() && (u - u.transpose()).norm() <= 1e-12 * u.norm();
    const double smallest = symmetric ? Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(u).eigenvalues().minCoeff() : NAN;
    if (!(smallest > 0.0)) {
      throw InvalidArgumentError(fmt::format("body '{}': its scale factors must be finite and above 0 (diagonal {} {} "
                                             "{})",
                                             body, u(0, 0), u(1, 1), u(2, 2)));
    }
  }
  if (options.subject_mass && !(std::isfinite(*options.subject_mass) && *options.subject_mass > 0.0)) {
    throw InvalidArgumentError(fmt::format("the subject mass must be a finite number of kg above 0, not {}",
                                           *options.subject_mass));
  }
}

}  // namespace

BodyScaling BodyScaling::factors(const Eigen::Vector3d& factors) {
  BodyScaling scaling;
  scaling.stretch = factors.asDiagonal();
  return scaling;
}

Eigen::Vector3d BodyScaling::apply(const Eigen::Vector3d& x) const { return map ? map(x) : Eigen::Vector3d(stretch * x); }

double BodyScaling::along(const Eigen::Vector3d& a) const { return (stretch * a).norm(); }

double BodyScaling::meanFactor() const {
  return (along(Eigen::Vector3d::UnitX()) + along(Eigen::Vector3d::UnitY()) + along(Eigen::Vector3d::UnitZ())) / 3.0;
}

bool BodyScaling::isAxisScale() const {
  return !map && stretch.isDiagonal(0.0);
}

InertiaRule parseInertiaRule(std::string_view text) {
  if (text == "stretch") return InertiaRule::Stretch;
  if (text == "scale-tool") return InertiaRule::ScaleTool;
  throw InvalidArgumentError(fmt::format("inertia rule '{}' is not one of stretch, scale-tool", text));
}

ScaledMechanics scaleModelMechanics(const OsimModel& model, const ModelScalingOptions& options) {
  checkOptions(model, options);
  ScaledMechanics result;
  result.subject_mass = options.subject_mass;
  const OsimMechanics mechanics = readMechanics(model);
  const std::vector<MusculotendonLength> before = defaultPoseLengths(model, mechanics);
  pugi::xml_document document;
  document.reset(*model.document);
  pugi::xml_node root = document.child("OpenSimDocument").child("Model");
  scaleLocations(model, options, root, result);
  scaleBodies(options, root, result);
  scaleContactGeometry(options, root);
  scaleJoints(mechanics, options, root, result.notes);
  // The lengths after scaling, measured on the scaled model as OpenSim would read it.
  const OsimModel scaled = parseOsimModel(osim_detail::documentText(document), model.origin);
  const std::vector<MusculotendonLength> after = defaultPoseLengths(scaled, readMechanics(scaled));
  scaleMuscles(mechanics, before, after, root, result);
  scaleMasses(mechanics, options, root, result);
  result.text = osim_detail::documentText(document);
  return result;
}

std::pair<std::string, Eigen::Vector3d> parseScaleFactorArgument(std::string_view argument) {
  const std::size_t equals = argument.find('=');
  const auto bad = [&](const std::string& why) {
    return InvalidArgumentError(fmt::format("--scale-factors '{}': {}; expected BODY=S or BODY=SX,SY,SZ",
                                            text::printable(argument), why));
  };
  if (equals == std::string_view::npos || equals == 0) throw bad("no BODY=");
  const std::string body(text::trim(argument.substr(0, equals)));
  std::vector<double> values;
  std::string_view rest = argument.substr(equals + 1);
  while (true) {
    const std::size_t comma = rest.find(',');
    const std::string token(text::trim(rest.substr(0, comma)));
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (token.empty() || end != token.c_str() + token.size()) throw bad(fmt::format("'{}' is not a number", token));
    if (!(std::isfinite(value) && value > 0.0)) throw bad(fmt::format("a factor must be finite and above 0, not {}", token));
    values.push_back(value);
    if (comma == std::string_view::npos) break;
    rest = rest.substr(comma + 1);
  }
  if (values.size() == 1) return {body, Eigen::Vector3d::Constant(values[0])};
  if (values.size() != 3) throw bad(fmt::format("{} factors", values.size()));
  return {body, Eigen::Vector3d(values[0], values[1], values[2])};
}

std::map<std::string, Eigen::Vector3d> collectScaleFactors(const std::vector<std::string>& arguments,
                                                           const std::map<std::string, Eigen::Vector3d>& from_setup,
                                                           const std::set<std::string>& fitted_bodies) {
  std::map<std::string, Eigen::Vector3d> factors = from_setup;
  std::set<std::string> named;
  for (const std::string& argument : arguments) {
    const auto [body, f] = parseScaleFactorArgument(argument);
    if (!named.insert(body).second) throw InvalidArgumentError(fmt::format("--scale-factors names body '{}' twice", body));
    factors[body] = f;
  }
  for (const auto& [body, f] : factors) {
    if (fitted_bodies.count(body) != 0) {
      throw InvalidArgumentError(fmt::format("body '{}' has both a fit (--fit) and scale factors; give it one of them",
                                             body));
    }
  }
  return factors;
}

std::map<std::string, Eigen::Vector3d> readScaleSet(const std::filesystem::path& setup) {
  const std::string text = readFile(setup);
  pugi::xml_document document;
  const pugi::xml_parse_result parsed = document.load_buffer(text.data(), text.size());
  if (!parsed) {
    throw ParseError(setup.string(), text::lineOfOffset(text, static_cast<std::size_t>(std::max<std::ptrdiff_t>(parsed.offset, 0))),
                     fmt::format("not well-formed XML: {}", parsed.description()));
  }
  const osim_detail::Reader reader(text, setup.string());
  std::map<std::string, Eigen::Vector3d> factors;
  for (const pugi::xpath_node found : document.select_nodes("//ScaleSet/objects/Scale")) {
    const pugi::xml_node scale = found.node();
    if (std::string(text::trim(scale.child_value("apply"))) == "false") continue;
    const std::string body(text::trim(scale.child_value("segment")));
    const std::string what = fmt::format("Scale of segment '{}'", text::printable(body));
    if (body.empty()) reader.fail(scale, "a Scale names no <segment>");
    if (!factors.emplace(body, reader.vector3(scale, "scales", what)).second) {
      reader.fail(scale, fmt::format("segment '{}' is scaled twice", body));
    }
  }
  if (factors.empty()) {
    throw ParseError(setup.string(), 0, "no ScaleSet with an applied Scale: osteoscale reads a setup's manual scale "
                                        "factors (ScaleSet), not its marker measurements");
  }
  return factors;
}

}  // namespace osteoscale
