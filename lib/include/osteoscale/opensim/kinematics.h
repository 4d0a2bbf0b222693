#pragma once
/// @file kinematics.h
/// What a model needs to be moved and measured: its joints, the inertial properties of
/// its bodies and its muscles' parameters (read on demand from a parsed model), the
/// bodies' poses by forward kinematics, and every musculotendon length in a pose
/// (docs/opensim.md, "Kinematics").

#include "osteoscale/opensim/opensim.h"

#include <Eigen/Geometry>

#include <array>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

/// A frame fixed on a body: a joint's PhysicalOffsetFrame, or the body itself.
struct OsimFrame {
  std::string name;  ///< the offset frame's name; the body's when the frame is the body
  std::string body;  ///< the body (or ground) it is fixed on
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  ///< metres, in the body's frame
  Eigen::Vector3d orientation = Eigen::Vector3d::Zero();  ///< body-fixed X, Y, Z rotations, radians
  bool offset = false;  ///< a PhysicalOffsetFrame (its translation is scaled with its body)
  std::size_t line = 0;

  /// The frame in its body's frame: translation, then body-fixed X-Y-Z rotations.
  Eigen::Isometry3d inBody() const;
};

/// One of a CustomJoint's six transform axes.
struct OsimTransformAxis {
  std::string name;        ///< rotation1..3 or translation1..3
  bool rotation = true;
  std::string coordinate;  ///< empty: the function is a constant
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  ///< unit, in the joint's parent frame
  OsimFunction function;
};

/// A joint's generalized coordinate. OpenSim stores a rotational coordinate in radians and
/// shows it in degrees; a translational one is metres in both.
struct OsimCoordinate {
  std::string name;
  std::string joint;
  /// Rotational: the coordinate turns its joint (a CustomJoint's rotation axis, a pin, a
  /// ball...), as OpenSim decides it (docs/opensim.md, "Poses").
  bool rotational = true;
  double default_value = 0.0;
  std::array<double, 2> range{-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  bool locked = false;
  std::size_t line = 0;
};

/// A joint between two bodies: the parent frame F and child frame M, and the transform
/// from F to M as a function of the joint's coordinates.
struct OsimJoint {
  std::string name;
  std::string type;  ///< CustomJoint, PinJoint, SliderJoint, WeldJoint, UniversalJoint, BallJoint, ...
  OsimFrame parent, child;
  std::vector<std::string> coordinates;  ///< in the joint's order
  std::vector<OsimTransformAxis> spatial_transform;  ///< CustomJoint: its six axes
  std::size_t line = 0;

  /// The child frame M in the parent frame F at coordinate values @p q (coordinates
  /// missing from @p q are 0). CustomJoint: rotations about its axes, body-fixed in order,
  /// then translations along its axes in F; the others as OpenSim defines them
  /// (docs/opensim.md, "Kinematics").
  Eigen::Isometry3d parentToChild(const std::map<std::string, double>& q) const;
};

struct OsimInertial {
  double mass = 0.0;  ///< kg
  Eigen::Vector3d mass_center = Eigen::Vector3d::Zero();  ///< metres, body frame
  /// Ixx Iyy Izz Ixy Ixz Iyz about the mass centre, kg m^2, as OpenSim stores them.
  std::array<double, 6> inertia{0, 0, 0, 0, 0, 0};
  std::size_t line = 0;
};

/// One PathWrap of a muscle's path: the wrap object, and the path points it may wrap
/// between (1-based into the path's points, inactive ones counted; -1: the ends).
struct OsimPathWrap {
  std::string wrap_object;
  int first_point = -1, last_point = -1;
  std::size_t line = 0;
};

struct OsimMuscleParameters {
  std::optional<double> optimal_fiber_length;  ///< metres
  std::optional<double> tendon_slack_length;   ///< metres
  std::vector<OsimPathWrap> path_wraps;        ///< the wrap objects its path may wrap over, with their ranges
};

struct OsimWrapObject {
  std::string name;
  std::string type;  ///< WrapCylinder, WrapSphere, WrapEllipsoid, WrapTorus, ...
  std::string body;
  std::size_t line = 0;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  ///< metres, in the body's frame
  Eigen::Vector3d rotation = Eigen::Vector3d::Zero();     ///< xyz_body_rotation, radians
  double radius = 0.0, length = 0.0;                      ///< sphere, cylinder (metres)
  Eigen::Vector3d dimensions = Eigen::Vector3d::Zero();   ///< an ellipsoid's semi-axes (metres)
  double inner_radius = 0.0, outer_radius = 0.0;          ///< a torus's tube and central circle (metres)
  std::string quadrant = "all";
  bool active = true;

  /// The object's frame in its body's frame.
  Eigen::Isometry3d inBody() const;
};

/// A model's mechanics, read from its element tree.
struct OsimMechanics {
  std::vector<OsimJoint> joints;
  std::vector<OsimCoordinate> coordinates;  ///< every joint's, in the model's order
  std::map<std::string, OsimInertial> inertial;  ///< per body (ground has none)
  std::map<std::string, OsimMuscleParameters> muscles;
  std::vector<OsimWrapObject> wrap_objects;
};

/// @throws ParseError naming the file, the line and the joint, for a joint whose frames
///         name no body or offset frame, a transform axis that is not six or not unit, or a
///         function of more than one coordinate.
OsimMechanics readMechanics(const OsimModel& model);

/// Every body's pose in ground at coordinates @p q (by forward kinematics from ground); a
/// body that no joint places (an atlas without joints) has none.
/// @throws InvalidArgumentError naming the joint, for a joint type that cannot be evaluated
///         (naming its line) or a joint no chain of joints reaches from ground
std::map<std::string, Eigen::Isometry3d> bodyPoses(const OsimModel& model, const OsimMechanics& mechanics,
                                                   const std::map<std::string, double>& q);

/// One muscle's path in a pose.
struct MusculotendonLength {
  std::string muscle;
  double length = std::numeric_limits<double>::quiet_NaN();  ///< metres; NaN when it cannot be computed
  std::vector<std::string> active_points;  ///< the path points that count, in order
  std::vector<std::string> wraps;          ///< the wrap objects on its path
  std::vector<std::string> wrapped;        ///< those it wraps over in this pose, in path order
  std::string unsupported;                 ///< why the length is NaN, else empty
};

/// Every muscle's length in the pose @p poses at coordinates @p q: the polyline through
/// its active points (a ConditionalPathPoint counts when its coordinate lies in its range;
/// a MovingPathPoint is evaluated at its coordinates), over its wrap objects where it
/// wraps (wrapping.h; WrapSphere, WrapCylinder, WrapEllipsoid and WrapTorus). A path over another kind of wrap
/// object is not computed: its length is NaN and `unsupported` names the object. So is a
/// path with a point on a body that no joint places.
std::vector<MusculotendonLength> musculotendonLengths(const OsimModel& model, const OsimMechanics& mechanics,
                                                      const std::map<std::string, Eigen::Isometry3d>& poses,
                                                      const std::map<std::string, double>& q);

/// The same at the model's default pose (every coordinate at its default_value).
std::vector<MusculotendonLength> defaultPoseLengths(const OsimModel& model, const OsimMechanics& mechanics);

/// The pose of COORD=VALUE @p arguments, each coordinate as OpenSim's GUI shows it: a
/// rotational one in degrees, a translational one in metres; the others at their defaults.
/// Returns the model's values (radians and metres).
/// @throws InvalidArgumentError naming the argument: no COORD=, a value that is not a finite
///         number, a coordinate the model lacks (with the names it has), or one named twice
std::map<std::string, double> poseFromArguments(const OsimModel& model, const OsimMechanics& mechanics,
                                                const std::vector<std::string>& arguments);

/// Every muscle's moment arm about @p coordinate at @p q, metres: -dL/dq, as OpenSim's
/// computeMomentArm defines it (positive where raising the coordinate shortens the path),
/// by a central difference of the exact lengths (docs/opensim.md, "Poses"). NaN where the
/// length is. @throws InvalidArgumentError for a coordinate the model lacks
std::vector<double> momentArms(const OsimModel& model, const OsimMechanics& mechanics,
                               const std::map<std::string, double>& q, const std::string& coordinate);

/// What `model lengths` measures in one pose: every muscle's length and its moment arms
/// about the coordinates asked for.
struct PoseMeasurement {
  std::vector<std::pair<std::string, double>> given;  ///< the pose's arguments, as given (degrees or metres)
  std::map<std::string, double> q;                    ///< every coordinate (radians or metres)
  std::vector<MusculotendonLength> lengths;
  std::map<std::string, std::vector<double>> moment_arms;  ///< per coordinate, in the muscles' order (metres)
};

/// Measures the model in the pose of @p pose_arguments (poseFromArguments()), with the
/// moment arms about each of @p moment_arm_coordinates.
PoseMeasurement measurePose(const OsimModel& model, const OsimMechanics& mechanics,
                            const std::vector<std::string>& pose_arguments,
                            const std::vector<std::string>& moment_arm_coordinates);

/// Body-fixed X, then Y, then Z rotations: OpenSim's orientation convention.
Eigen::Matrix3d bodyFixedXYZ(const Eigen::Vector3d& angles);

/// A frame at @p translation, turned by body-fixed X-Y-Z @p angles: how OpenSim places an
/// offset frame or a wrap object on its body.
Eigen::Isometry3d bodyFixedPlacement(const Eigen::Vector3d& translation, const Eigen::Vector3d& angles);

}  // namespace osteoscale
