#pragma once
/// @file fitted_model.h
/// An OpenSim model whose fitted bodies follow their bone fits (docs/opensim.md, "Body
/// frames on the subject"): each fitted body's frame on the subject is the atlas body's
/// frame carried by its fit, every location on it is written in that frame, and the rest
/// of the model (joints, muscle-tendon parameters, masses) is scaled as OpenSim's Scale
/// Tool scales it (scale_tool.h).

#include "osteoscale/core/warning.h"
#include "osteoscale/opensim/scale_tool.h"
#include "osteoscale/scaling/scaling.h"

#include <Eigen/Core>

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

/// The frame a fit gives a body on the subject.
struct SubjectBodyFrame {
  std::string atlas_body;  ///< the fitted atlas body
  std::string body;        ///< the body written: the atlas body, or its counterpart on a mirror
  bool mirrored = false;
  bool similarity = true;  ///< the fit is a similarity: the body is scaled by s on every axis
  double scale = 1.0;      ///< a similarity's s
  /// mm, subject frame: the map of the atlas body's origin.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  /// The written body's axes in the subject frame (columns), a rotation: the rotation R of
  /// the polar decomposition J = R U of the map's Jacobian at the atlas origin, times the
  /// model's left-right reflection M = diag(1, 1, -1) on a mirror.
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  /// The written body's locations (metres, its own frame) before -> after.
  BodyScaling scaling;

  /// A subject point (mm) in the written body's frame (mm).
  Eigen::Vector3d toBody(const Eigen::Vector3d& subject) const { return axes.transpose() * (subject - origin); }
};

/// The frame of @p atlas_body under @p mapping. On a mirror the written body is the
/// counterpart (side tokens swapped by @p labels) and its own locations y are taken as
/// the reflection M y of the atlas body's.
SubjectBodyFrame subjectBodyFrame(const std::string& atlas_body, const BoneMapping& mapping, const SideLabels& labels);

/// Where the fits of a joint's two bodies put its centre, as a check of the fits.
struct JointCentreCheck {
  std::string joint, parent_body, child_body;
  Eigen::Vector3d from_parent = Eigen::Vector3d::Zero();  ///< mm, subject frame, by the parent body's fit
  Eigen::Vector3d from_child = Eigen::Vector3d::Zero();   ///< mm, subject frame, by the child body's fit
  double distance = 0.0;  ///< mm
  double bound = 0.0;     ///< mm: beyond it, a warning (docs/opensim.md, "Joints between fitted bones")
};

struct ScaledModelOptions {
  SideLabels side_labels;
  std::optional<double> subject_mass;  ///< kg, as in ModelScalingOptions
  InertiaRule inertia = InertiaRule::Stretch;  ///< as in ModelScalingOptions
  /// Bodies without a fit scaled by the Scale Tool's factors (sx, sy, sz).
  std::map<std::string, Eigen::Vector3d> scale_factors;
  /// Per fitted body (atlas name): the subject's own bone, a mesh file in the written
  /// body's frame, relative to where the model is written. It becomes the body's first
  /// geometry.
  std::map<std::string, std::string> subject_geometry;
  /// Per fitted body whose fit is not a similarity: its meshes mapped into the written
  /// body's frame, one per mesh of the body, which replace the body's own. (Under a
  /// similarity the body's own meshes, scaled by s, are exactly the mapped meshes.)
  std::map<std::string, std::vector<std::string>> specimen_geometry;
};

struct ScaledModel {
  std::string text;  ///< the .osim document
  std::vector<SubjectBodyFrame> frames;
  ScaledMechanics mechanics;  ///< the Scale Tool part: muscles, masses
  std::vector<JointCentreCheck> joints;
  std::vector<std::string> notes;
  std::vector<Warning> warnings;
};

/// @p model with every body of @p bones (or its counterpart, on a mirror) in the frame
/// its fit gives it, and the model scaled accordingly.
/// @throws InvalidArgumentError for a mirror whose counterpart body is missing, a body
///         fitted twice (directly and as a counterpart), and what scaleModelMechanics()
///         refuses
ScaledModel scaleModel(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                       const ScaledModelOptions& options = {});

}  // namespace osteoscale
