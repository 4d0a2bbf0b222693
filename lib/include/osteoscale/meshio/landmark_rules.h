#pragma once
/// @file landmark_rules.h
/// Landmarks located on a bone mesh by explicit, re-derivable rules, so that a landmark
/// file says exactly how each point was found. A rule works in the bone's anatomical
/// frame (anterior, superior, lateral), given as directions in the mesh's coordinates,
/// and selects vertices by region: fractions of the bone's extent along each anatomical
/// axis (0 = the most posterior / inferior / medial vertex, 1 = the most anterior /
/// superior / lateral).
///
/// Rules:
/// - `extreme`: the vertex farthest along a direction (a combination of the axes);
/// - `sphere_centre`: the centre of the least-squares sphere through the vertices;
/// - `centroid`: the mean of the vertices.

#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh.h"

#include <filesystem>
#include <string>
#include <vector>

namespace osteoscale {

/// The anatomical axes of a mesh's frame, as unit vectors in mesh coordinates.
struct AnatomicalFrame {
  Eigen::Vector3d anterior = Eigen::Vector3d::UnitX();
  Eigen::Vector3d superior = Eigen::Vector3d::UnitY();
  Eigen::Vector3d lateral = Eigen::Vector3d::UnitZ();

  /// The side of the bone the frame describes: (anterior, superior, lateral) is
  /// right-handed for a right bone (lateral = anterior x superior) and left-handed for a
  /// left one (docs/landmark-rules.md).
  std::string side() const { return anterior.cross(superior).dot(lateral) > 0.0 ? "right" : "left"; }
};

/// One landmark's definition and rule.
struct LandmarkRule {
  enum class Kind { Extreme, SphereCentre, Centroid };
  std::string name;
  std::string definition;  ///< the anatomical definition, in words
  Kind kind = Kind::Extreme;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  ///< (anterior, superior, lateral) weights, Extreme only
  /// Region as [low, high] fractions along (anterior, superior, lateral).
  Eigen::Vector3d region_low = Eigen::Vector3d::Zero();
  Eigen::Vector3d region_high = Eigen::Vector3d::Ones();
};

/// A bone's rules (names, definitions, rules), shared by every specimen of that bone.
struct LandmarkRuleSet {
  std::string origin;
  std::vector<LandmarkRule> rules;
};

/// Everything needed to derive one specimen's landmarks: read from a TOML file with
/// `mesh`, `mesh_units`, `rules`, `output`, `output_units` and a `[frame]` table; paths
/// are relative to the file.
struct LandmarkDerivation {
  std::filesystem::path mesh;
  LengthUnit mesh_unit = LengthUnit::Millimetre;
  std::filesystem::path rules;
  std::filesystem::path output;
  LengthUnit output_unit = LengthUnit::Millimetre;
  AnatomicalFrame frame;
  /// `align_long_axis = true` in [frame]: the superior axis is replaced by the mesh's
  /// principal long axis (see alignToLongAxis()), for meshes in an image frame in which
  /// the bone stands tilted.
  bool align_long_axis = false;
  /// `side = "left"` or `"right"`, when the file says: the frame's handedness must agree.
  std::string side;
};

/// @p frame with its superior axis replaced by the principal axis of largest variance of
/// @p mesh's vertices (signed to agree with the given superior), and anterior and lateral
/// made orthogonal to it, keeping the given lateral side.
AnatomicalFrame alignToLongAxis(const TriangleMesh& mesh, const AnatomicalFrame& frame);

/// The frame a derivation uses on @p mesh: its own, aligned to the long axis if it says so.
AnatomicalFrame derivationFrame(const LandmarkDerivation& derivation, const TriangleMesh& mesh);

/// Parses a bone's rule file (TOML, `[[landmark]]` tables with name, definition, rule,
/// direction, region). @throws ParseError naming the file, line and key
LandmarkRuleSet readLandmarkRules(const std::filesystem::path& path);

/// Parses a specimen's derivation file. @throws ParseError naming the file, line and key
LandmarkDerivation readLandmarkDerivation(const std::filesystem::path& path);

/// Applies @p rules to @p mesh in @p frame. Each landmark carries `definition` and
/// `method` columns that say how it was found, with the vertex id for Extreme rules.
/// @throws InvalidArgumentError when a rule's region holds no vertex (or too few for a sphere)
LandmarkSet deriveLandmarks(const TriangleMesh& mesh, const AnatomicalFrame& frame, const LandmarkRuleSet& rules);

}  // namespace osteoscale
