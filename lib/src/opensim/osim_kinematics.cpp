// Forward kinematics and musculotendon lengths (kinematics.h; docs/opensim.md,
// "Kinematics").

#include "osteoscale/opensim/kinematics.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/text_fields.h"
#include "osteoscale/opensim/wrapping.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <set>

namespace osteoscale {

namespace {

double valueOf(const std::map<std::string, double>& q, const std::string& coordinate) {
  const auto found = q.find(coordinate);
  return found == q.end() ? 0.0 : found->second;
}

/// The joint's i-th coordinate's value (0 when the joint declares fewer).
double coordinateValue(const OsimJoint& joint, const std::map<std::string, double>& q, std::size_t i) {
  return i < joint.coordinates.size() ? valueOf(q, joint.coordinates[i]) : 0.0;
}

Eigen::Isometry3d customJoint(const OsimJoint& joint, const std::map<std::string, double>& q) {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  for (const OsimTransformAxis& axis : joint.spatial_transform) {
    const double value = axis.function(axis.coordinate.empty() ? 0.0 : valueOf(q, axis.coordinate));
    if (axis.rotation) {
      rotation = rotation * Eigen::AngleAxisd(value, axis.axis).toRotationMatrix();  // body-fixed sequence
    } else {
      translation += value * axis.axis;  // along an axis of the parent frame
    }
  }
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = rotation;
  x.translation() = translation;
  return x;
}

}  // namespace

Eigen::Matrix3d bodyFixedXYZ(const Eigen::Vector3d& angles) {
  return (Eigen::AngleAxisd(angles.x(), Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(angles.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(angles.z(), Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

Eigen::Isometry3d bodyFixedPlacement(const Eigen::Vector3d& translation, const Eigen::Vector3d& angles) {
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = bodyFixedXYZ(angles);
  x.translation() = translation;
  return x;
}

Eigen::Isometry3d OsimFrame::inBody() const { return bodyFixedPlacement(translation, orientation); }

Eigen::Isometry3d OsimJoint::parentToChild(const std::map<std::string, double>& q) const {
  const auto value = [&](std::size_t i) { return coordinateValue(*this, q, i); };
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  if (type == "CustomJoint") return customJoint(*this, q);
  if (type == "WeldJoint") return x;
  if (type == "PinJoint") {
    x.linear() = Eigen::AngleAxisd(value(0), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  } else if (type == "SliderJoint") {
    x.translation() = value(0) * Eigen::Vector3d::UnitX();
  } else if (type == "UniversalJoint") {
    x.linear() = bodyFixedXYZ({value(0), value(1), 0.0});
  } else if (type == "BallJoint" || type == "GimbalJoint") {
    x.linear() = bodyFixedXYZ({value(0), value(1), value(2)});
  } else if (type == "FreeJoint") {
    x.linear() = bodyFixedXYZ({value(0), value(1), value(2)});
    x.translation() = Eigen::Vector3d(value(3), value(4), value(5));
  } else if (type == "PlanarJoint") {
    x.linear() = Eigen::AngleAxisd(value(0), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    x.translation() = Eigen::Vector3d(value(1), value(2), 0.0);
  } else {
    throw InvalidArgumentError(fmt::format(
        "joint '{}' (line {}): a {} cannot be evaluated (CustomJoint, PinJoint, SliderJoint, WeldJoint, "
        "UniversalJoint, BallJoint, GimbalJoint, FreeJoint, PlanarJoint)",
        name, line, type));
  }
  return x;
}

std::map<std::string, Eigen::Isometry3d> bodyPoses(const OsimModel& model, const OsimMechanics& mechanics,
                                                   const std::map<std::string, double>& q) {
  std::map<std::string, Eigen::Isometry3d> poses{{"ground", Eigen::Isometry3d::Identity()}};
  // Joints may be listed in any order: place every child whose parent is placed, until
  // none is left (a tree of n joints takes at most n rounds).
  std::vector<const OsimJoint*> pending;
  for (const OsimJoint& joint : mechanics.joints) pending.push_back(&joint);
  while (!pending.empty()) {
    std::vector<const OsimJoint*> still;
    for (const OsimJoint* joint : pending) {
      const auto parent = poses.find(joint->parent.body);
      if (parent == poses.end()) {
        still.push_back(joint);
        continue;
      }
      Eigen::Isometry3d motion;
      try {
        motion = joint->parentToChild(q);
      } catch (const InvalidArgumentError& e) {
        throw InvalidArgumentError(fmt::format("{}: {}", model.origin, e.what()));
      }
      // ground_X_child = ground_X_parent * parent_X_F * F_X_M(q) * (child_X_M)^-1
      poses[joint->child.body] = parent->second * joint->parent.inBody() * motion * joint->child.inBody().inverse();
    }
    if (still.size() == pending.size()) {
      throw InvalidArgumentError(fmt::format("{}: joint '{}' (line {}) hangs from '{}', which no chain of joints "
                                             "reaches from ground",
                                             model.origin, still.front()->name, still.front()->line,
                                             still.front()->parent.body));
    }
    pending = std::move(still);
  }
  return poses;
}

namespace {

/// A point of a path in ground: a path point (its index in the path's points), or a
/// tangent point of a wrap (the PathWrap's index); between a wrap's two tangent points
/// the path runs over the object's surface.
struct PathNode {
  Eigen::Vector3d ground = Eigen::Vector3d::Zero();
  int point = -1;
  int wrap = -1;
  double surface = 0.0;  ///< on a first tangent point: the length over the surface to the second
};

double pathLength(const std::vector<PathNode>& path) {
  double length = 0.0;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const bool over_surface = path[i].wrap >= 0 && path[i + 1].wrap == path[i].wrap;
    length += over_surface ? path[i].surface : (path[i + 1].ground - path[i].ground).norm();
  }
  return length;
}

/// The wrap object a PathWrap names, placed in ground.
struct PlacedWrap {
  const OsimWrapObject* object = nullptr;
  Eigen::Isometry3d in_ground = Eigen::Isometry3d::Identity();
  WrapQuadrant quadrant;
};

std::optional<WrapResultPath> wrapSegment(const PlacedWrap& wrap, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Isometry3d to_object = wrap.in_ground.inverse();
  const Eigen::Vector3d p1 = to_object * a, p2 = to_object * b;
  if (wrap.object->type == "WrapSphere") return wrapOverSphere(p1, p2, wrap.object->radius, wrap.quadrant);
  if (wrap.object->type == "WrapEllipsoid") return wrapOverEllipsoid(p1, p2, wrap.object->dimensions, wrap.quadrant);
  if (wrap.object->type == "WrapTorus") {
    return wrapOverTorus(p1, p2, wrap.object->inner_radius, wrap.object->outer_radius, wrap.quadrant);
  }
  return wrapOverCylinder(p1, p2, wrap.object->radius, wrap.object->length, wrap.quadrant);
}

/// Wraps @p path over one object, on the segment of its range that OpenSim would pick: the
/// first the straight line passes through, else the one whose length grows least.
void applyWrap(std::vector<PathNode>& path, int index, const OsimPathWrap& path_wrap, const PlacedWrap& wrap,
               std::size_t point_count) {
  path.erase(std::remove_if(path.begin(), path.end(), [&](const PathNode& n) { return n.wrap == index; }), path.end());
  const int first = path_wrap.first_point < 1 ? 0 : path_wrap.first_point - 1;
  const int last = path_wrap.last_point < 1 ? static_cast<int>(point_count) - 1 : path_wrap.last_point - 1;
  std::ptrdiff_t start = -1, end = -1;
  for (std::size_t k = 0; k < path.size(); ++k) {
    if (path[k].point < 0 || path[k].point < first || path[k].point > last) continue;
    if (start < 0) start = static_cast<std::ptrdiff_t>(k);
    end = static_cast<std::ptrdiff_t>(k);
  }
  if (start < 0) return;
  std::optional<std::pair<std::ptrdiff_t, WrapResultPath>> best;
  double least_change = std::numeric_limits<double>::infinity();
  for (std::ptrdiff_t k = start; k < end; ++k) {
    const PathNode& a = path[k];
    const PathNode& b = path[k + 1];
    if (a.wrap >= 0 && a.wrap == b.wrap) continue;  // over another object's surface
    const std::optional<WrapResultPath> result = wrapSegment(wrap, a.ground, b.ground);
    if (!result) continue;
    const double change = result->length - (b.ground - a.ground).norm();
    if (result->mandatory) {
      best.emplace(k, *result);
      break;
    }
    if (change < least_change) {
      least_change = change;
      best.emplace(k, *result);
    }
  }
  if (!best) return;
  PathNode first_tangent, second_tangent;
  first_tangent.ground = wrap.in_ground * best->second.first_tangent;
  first_tangent.wrap = second_tangent.wrap = index;
  first_tangent.surface = best->second.surface_length;
  second_tangent.ground = wrap.in_ground * best->second.second_tangent;
  path.insert(path.begin() + best->first + 1, {first_tangent, second_tangent});
}

/// The muscle's wrap objects placed in ground; empty `unsupported` when all can be.
std::vector<PlacedWrap> placeWraps(const std::string& origin, const OsimMechanics& mechanics,
                                   const OsimMuscleParameters& parameters,
                                   const std::map<std::string, Eigen::Isometry3d>& poses, std::string& unsupported) {
  std::vector<PlacedWrap> placed;
  for (const OsimPathWrap& path_wrap : parameters.path_wraps) {
    const auto object = std::find_if(mechanics.wrap_objects.begin(), mechanics.wrap_objects.end(),
                                     [&](const OsimWrapObject& o) { return o.name == path_wrap.wrap_object; });
    if (object == mechanics.wrap_objects.end()) {
      unsupported = fmt::format("its PathWrap ({}:{}) names no wrap object '{}'", origin, path_wrap.line,
                                path_wrap.wrap_object);
      return {};
    }
    const std::set<std::string> computed{"WrapSphere", "WrapCylinder", "WrapEllipsoid", "WrapTorus"};
    if (computed.count(object->type) == 0) {
      unsupported = fmt::format("its path wraps over '{}', a {} ({}:{}), which is not computed (WrapSphere, "
                                "WrapCylinder, WrapEllipsoid and WrapTorus are)",
                                object->name, object->type, origin, object->line);
      return {};
    }
    const auto pose = poses.find(object->body);
    if (pose == poses.end()) {
      unsupported = fmt::format("body '{}' of wrap object '{}' has no joint that places it", object->body, object->name);
      return {};
    }
    PlacedWrap wrap;
    wrap.object = &*object;
    wrap.in_ground = pose->second * object->inBody();
    try {
      wrap.quadrant = WrapQuadrant::parse(object->quadrant);
    } catch (const InvalidArgumentError& e) {
      throw InvalidArgumentError(fmt::format("{}:{}: {} '{}': {}", origin, object->line, object->type, object->name, e.what()));
    }
    placed.push_back(wrap);
  }
  return placed;
}

/// The path's active points in ground, or empty with @p unsupported set.
std::vector<PathNode> activePoints(const OsimMuscle& muscle, const std::map<std::string, Eigen::Isometry3d>& poses,
                                   const std::map<std::string, double>& q, MusculotendonLength& result) {
  std::vector<PathNode> path;
  for (std::size_t i = 0; i < muscle.points.size(); ++i) {
    const OsimPathPoint& point = muscle.points[i];
    Eigen::Vector3d location = point.location;
    if (point.type == "ConditionalPathPoint") {
      const double value = valueOf(q, point.coordinate);
      if (value < point.range[0] || value > point.range[1]) continue;
    } else if (point.type == "MovingPathPoint") {
      for (int k = 0; k < 3; ++k) location[k] = point.moving[k](valueOf(q, point.moving_coordinates[k]));
    }
    const auto pose = poses.find(point.body);
    if (pose == poses.end()) {
      result.unsupported = fmt::format("body '{}' has no joint that places it", point.body);
      return {};
    }
    PathNode node;
    node.ground = pose->second * location;
    node.point = static_cast<int>(i);
    path.push_back(node);
    result.active_points.push_back(point.name);
  }
  return path;
}

}  // namespace

Eigen::Isometry3d OsimWrapObject::inBody() const { return bodyFixedPlacement(translation, rotation); }

std::vector<MusculotendonLength> musculotendonLengths(const OsimModel& model, const OsimMechanics& mechanics,
                                                      const std::map<std::string, Eigen::Isometry3d>& poses,
                                                      const std::map<std::string, double>& q) {
  std::vector<MusculotendonLength> lengths;
  const OsimMuscleParameters none;
  for (const OsimMuscle& muscle : model.muscles) {
    MusculotendonLength result;
    result.muscle = muscle.name;
    const auto found = mechanics.muscles.find(muscle.name);
    const OsimMuscleParameters& parameters = found == mechanics.muscles.end() ? none : found->second;
    for (const OsimPathWrap& path_wrap : parameters.path_wraps) result.wraps.push_back(path_wrap.wrap_object);
    std::vector<PathNode> path = activePoints(muscle, poses, q, result);
    const std::vector<PlacedWrap> wraps =
        result.unsupported.empty() ? placeWraps(model.origin, mechanics, parameters, poses, result.unsupported) : std::vector<PlacedWrap>{};
    if (!result.unsupported.empty()) {
      lengths.push_back(std::move(result));
      continue;
    }
    // One object: one pass. Several: passes until the length settles, as OpenSim iterates,
    // each object's wrap starting from the others'.
    const int passes = wraps.size() < 2 ? 1 : 8;
    double previous = std::numeric_limits<double>::infinity();
    for (int pass = 0; pass < passes; ++pass) {
      for (std::size_t w = 0; w < wraps.size(); ++w) {
        if (!wraps[w].object->active) continue;
        applyWrap(path, static_cast<int>(w), parameters.path_wraps[w], wraps[w], muscle.points.size());
      }
      const double length = pathLength(path);
      if (std::abs(length - previous) < 1e-12) break;
      previous = length;
    }
    for (const PathNode& node : path) {
      if (node.wrap >= 0 && node.surface > 0.0) result.wrapped.push_back(wraps[node.wrap].object->name);
    }
    result.length = pathLength(path);
    lengths.push_back(std::move(result));
  }
  return lengths;
}

std::vector<MusculotendonLength> defaultPoseLengths(const OsimModel& model, const OsimMechanics& mechanics) {
  return musculotendonLengths(model, mechanics, bodyPoses(model, mechanics, model.coordinate_defaults),
                              model.coordinate_defaults);
}

namespace {

const OsimCoordinate& coordinateNamed(const OsimMechanics& mechanics, const std::string& name, const std::string& what) {
  for (const OsimCoordinate& c : mechanics.coordinates) {
    if (c.name == name) return c;
  }
  std::vector<std::string> names;
  for (const OsimCoordinate& c : mechanics.coordinates) names.push_back(c.name);
  const std::vector<std::string> near = text::nearestNames(name, names);
  throw InvalidArgumentError(fmt::format("{}: the model has no coordinate '{}'{} (it has {})", what, text::printable(name),
                                         near.empty() ? "" : fmt::format("; did you mean '{}'?", near.front()),
                                         text::joinLimited(names, 12)));
}

}  // namespace

namespace {

/// The pose's arguments, checked, as given: each coordinate with its value in degrees or
/// metres (poseFromArguments()).
std::vector<std::pair<std::string, double>> givenPose(const OsimMechanics& mechanics,
                                                      const std::vector<std::string>& arguments) {
  std::vector<std::pair<std::string, double>> given;
  std::set<std::string> named;
  for (const std::string& argument : arguments) {
    const std::string what = fmt::format("--pose '{}'", text::printable(argument));
    const std::size_t equals = argument.find('=');
    if (equals == std::string::npos || equals == 0) {
      throw InvalidArgumentError(
          what + ": expected COORD=VALUE (degrees for a rotational coordinate, metres for a translational one)");
    }
    const std::string name(text::trim(std::string_view(argument).substr(0, equals)));
    (void)coordinateNamed(mechanics, name, what);
    const std::optional<double> value = text::tryParseNumber(std::string_view(argument).substr(equals + 1));
    if (!value) throw InvalidArgumentError(what + ": the value is not a finite number");
    if (!named.insert(name).second) throw InvalidArgumentError(fmt::format("{}: coordinate '{}' is named twice", what, name));
    given.emplace_back(name, *value);
  }
  return given;
}

/// The model's coordinates (radians and metres) in the pose @p given, the others at their defaults.
std::map<std::string, double> poseOf(const OsimModel& model, const OsimMechanics& mechanics,
                                     const std::vector<std::pair<std::string, double>>& given) {
  std::map<std::string, double> q = model.coordinate_defaults;
  for (const auto& [name, value] : given) {
    q[name] = coordinateNamed(mechanics, name, "--pose").rotational ? value * M_PI / 180.0 : value;
  }
  return q;
}

}  // namespace

std::map<std::string, double> poseFromArguments(const OsimModel& model, const OsimMechanics& mechanics,
                                                const std::vector<std::string>& arguments) {
  return poseOf(model, mechanics, givenPose(mechanics, arguments));
}

std::vector<double> momentArms(const OsimModel& model, const OsimMechanics& mechanics,
                               const std::map<std::string, double>& q, const std::string& coordinate) {
  (void)coordinateNamed(mechanics, coordinate, "--moment-arms");
  // A central difference of the exact lengths: its truncation (h^2/6 times the third
  // derivative; 2e-9 m at gait2392's knee) and its rounding (1e-16 L / h, 1e-11 m) at h = 1e-6.
  constexpr double h = 1e-6;
  const double at = q.count(coordinate) != 0 ? q.at(coordinate) : 0.0;
  const auto lengthsAt = [&](double value) {
    std::map<std::string, double> shifted = q;
    shifted[coordinate] = value;
    return musculotendonLengths(model, mechanics, bodyPoses(model, mechanics, shifted), shifted);
  };
  const std::vector<MusculotendonLength> up = lengthsAt(at + h), down = lengthsAt(at - h);
  std::vector<double> arms(up.size());
  for (std::size_t m = 0; m < up.size(); ++m) arms[m] = -(up[m].length - down[m].length) / (2.0 * h);
  return arms;
}

PoseMeasurement measurePose(const OsimModel& model, const OsimMechanics& mechanics,
                            const std::vector<std::string>& pose_arguments,
                            const std::vector<std::string>& moment_arm_coordinates) {
  PoseMeasurement measured;
  measured.given = givenPose(mechanics, pose_arguments);
  measured.q = poseOf(model, mechanics, measured.given);
  measured.lengths = musculotendonLengths(model, mechanics, bodyPoses(model, mechanics, measured.q), measured.q);
  for (const std::string& coordinate : moment_arm_coordinates) {
    if (measured.moment_arms.count(coordinate) != 0) {
      throw InvalidArgumentError(fmt::format("--moment-arms names coordinate '{}' twice", text::printable(coordinate)));
    }
    measured.moment_arms[coordinate] = momentArms(model, mechanics, measured.q, coordinate);
  }
  return measured;
}

}  // namespace osteoscale
