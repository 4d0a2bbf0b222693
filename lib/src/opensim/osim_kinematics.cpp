// Forward kinematics and musculotendon lengths (kinematics.h; docs/opensim.md,
// "Kinematics").

#include "osteoscale/opensim/kinematics.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <cmath>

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

Eigen::Isometry3d OsimFrame::inBody() const {
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = bodyFixedXYZ(orientation);
  x.translation() = translation;
  return x;
}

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

std::vector<MusculotendonLength> musculotendonLengths(const OsimModel& model, const OsimMechanics& mechanics,
                                                      const std::map<std::string, Eigen::Isometry3d>& poses,
                                                      const std::map<std::string, double>& q) {
  std::vector<MusculotendonLength> lengths;
  for (const OsimMuscle& muscle : model.muscles) {
    MusculotendonLength result;
    result.muscle = muscle.name;
    const auto parameters = mechanics.muscles.find(muscle.name);
    if (parameters != mechanics.muscles.end()) result.wraps = parameters->second.wraps;
    if (!result.wraps.empty()) {
      result.unsupported = fmt::format("its path wraps over '{}', and wrapping is not computed",
                                       result.wraps.front());
      lengths.push_back(std::move(result));
      continue;
    }
    double length = 0.0;
    std::optional<Eigen::Vector3d> previous;
    for (const OsimPathPoint& point : muscle.points) {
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
        break;
      }
      const Eigen::Vector3d in_ground = pose->second * location;
      if (previous) length += (in_ground - *previous).norm();
      previous = in_ground;
      result.active_points.push_back(point.name);
    }
    if (result.unsupported.empty()) result.length = length;
    lengths.push_back(std::move(result));
  }
  return lengths;
}

std::vector<MusculotendonLength> defaultPoseLengths(const OsimModel& model, const OsimMechanics& mechanics) {
  return musculotendonLengths(model, mechanics, bodyPoses(model, mechanics, model.coordinate_defaults),
                              model.coordinate_defaults);
}

}  // namespace osteoscale
