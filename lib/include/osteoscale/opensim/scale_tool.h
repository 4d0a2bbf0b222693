#pragma once
/// @file scale_tool.h
/// A model scaled body by body as OpenSim's Scale Tool scales it (docs/opensim.md,
/// "Scaling a model"): every location on a body through that body's scaling, the joint
/// frames and translation functions, the wrap objects, the masses and inertias, and each
/// muscle's optimal fibre length and tendon slack length by the ratio of its
/// musculotendon length after to before, in the default pose.

#include "osteoscale/core/warning.h"
#include "osteoscale/opensim/kinematics.h"

#include <Eigen/Core>

#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace osteoscale {

/// How one body changes, in its own frame (metres).
struct BodyScaling {
  /// The linear part: diag(sx, sy, sz) for the Scale Tool's factors; a symmetric
  /// positive-definite stretch for a fit (the fit's Jacobian without its rotation).
  Eigen::Matrix3d stretch = Eigen::Matrix3d::Identity();
  /// Where a location goes. Empty: x -> stretch x.
  std::function<Eigen::Vector3d(const Eigen::Vector3d&)> map;
  /// The stretch of the body as a whole, which its mass (det) and inertia follow; empty:
  /// `stretch`. A spline's Jacobian at the origin is local; its affine part is the bone's.
  std::optional<Eigen::Matrix3d> whole_body_stretch;

  /// The Scale Tool's factors (sx, sy, sz) along the body's axes.
  static BodyScaling factors(const Eigen::Vector3d& factors);
  Eigen::Vector3d apply(const Eigen::Vector3d& x) const;
  /// How much a length along unit direction @p a (body frame) grows: |stretch a|.
  double along(const Eigen::Vector3d& a) const;
  /// The mean of along() the body's three axes: OpenSim's factor for a sphere's radius.
  double meanFactor() const;
  /// A pure scale by axis factors (no map, a diagonal stretch).
  bool isAxisScale() const;
};

/// How a scaled body's inertia is found (docs/opensim.md, "Masses and inertias").
enum class InertiaRule {
  /// The body's mass distribution stretched with it: exact for any stretch.
  Stretch,
  /// OpenSim's Scale Tool: under unequal axis factors the body is taken for a cylinder
  /// along its smallest moment, whose radius and length are scaled. Equal factors, and
  /// any stretch that is not along the body's axes, follow Stretch (the two agree there).
  ScaleTool,
};

/// "stretch" or "scale-tool". @throws InvalidArgumentError naming @p text otherwise
InertiaRule parseInertiaRule(std::string_view text);

struct ModelScalingOptions {
  std::map<std::string, BodyScaling> bodies;  ///< by body name; the others are not scaled
  /// kg: the model's masses are multiplied by subject mass / model mass, so that their
  /// distribution is kept (the Scale Tool's preserve_mass_distribution). Without it each
  /// scaled body's mass follows its volume, det(stretch).
  std::optional<double> subject_mass;
  InertiaRule inertia = InertiaRule::Stretch;
};

struct MuscleScaling {
  std::string muscle;
  double length_before = 0.0;  ///< metres, default pose
  double length_after = 0.0;
  bool scaled = false;         ///< its fibre and tendon slack lengths were multiplied by after / before
  std::string reason;          ///< why not, when not
  std::optional<double> optimal_fiber_length_before, optimal_fiber_length_after;
  std::optional<double> tendon_slack_length_before, tendon_slack_length_after;
};

struct BodyMassScaling {
  std::string body;
  double mass_before = 0.0, mass_after = 0.0;  ///< kg
};

struct ScaledMechanics {
  std::string text;  ///< the scaled .osim document
  std::vector<MuscleScaling> muscles;
  std::vector<BodyMassScaling> bodies;
  double model_mass_before = 0.0, model_mass_after = 0.0;  ///< kg
  std::optional<double> subject_mass;  ///< kg, when the masses were set from it
  std::vector<Warning> warnings;  ///< muscles left unscaled, with why
  std::vector<std::string> notes;
};

/// @p model with the bodies of @p options scaled.
/// @throws InvalidArgumentError for a body the model lacks, a factor or mass that is not
///         finite and positive, a joint that cannot be evaluated, or a LinearFunction
///         location on a body scaled other than by axis factors
ScaledMechanics scaleModelMechanics(const OsimModel& model, const ModelScalingOptions& options);

/// "BODY=S" (one factor on every axis) or "BODY=SX,SY,SZ", as `scale --scale-factors`
/// takes it. @throws InvalidArgumentError naming the argument
std::pair<std::string, Eigen::Vector3d> parseScaleFactorArgument(std::string_view argument);

/// The factors of @p arguments (parseScaleFactorArgument()) and of a setup's ScaleSet
/// @p from_setup, the arguments overriding the setup body by body.
/// @throws InvalidArgumentError for a body named twice in @p arguments, or one that is
///         also in @p fitted_bodies
std::map<std::string, Eigen::Vector3d> collectScaleFactors(const std::vector<std::string>& arguments,
                                                           const std::map<std::string, Eigen::Vector3d>& from_setup,
                                                           const std::set<std::string>& fitted_bodies);

/// The `ScaleSet` of an OpenSim Scale Tool setup file: per body, its three factors, for
/// every Scale whose <apply> is true. @throws ParseError naming the file and line
std::map<std::string, Eigen::Vector3d> readScaleSet(const std::filesystem::path& setup);

}  // namespace osteoscale
