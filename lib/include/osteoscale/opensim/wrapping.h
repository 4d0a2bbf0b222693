#pragma once
/// @file wrapping.h
/// A path segment over an OpenSim wrap object (docs/opensim.md, "Wrapping"): when it
/// wraps, as OpenSim decides it (the object's quadrant, the segment's points), and the
/// exact shortest path over the object on the side that decision picks.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

/// An OpenSim quadrant: "all" (no constraint), or a side of the object, "+x" ... "-z".
struct WrapQuadrant {
  int axis = -1;  ///< 0, 1, 2; -1 for all
  int sign = 0;   ///< +1 or -1; 0 for all

  /// @throws InvalidArgumentError naming @p text and the accepted values
  static WrapQuadrant parse(const std::string& text);
};

/// The wrapped part of a segment, in the wrap object's frame.
struct WrapResultPath {
  Eigen::Vector3d first_tangent = Eigen::Vector3d::Zero();   ///< where the path meets the object
  Eigen::Vector3d second_tangent = Eigen::Vector3d::Zero();  ///< where it leaves it
  double surface_length = 0.0;  ///< along the object, between the two tangent points
  double length = 0.0;          ///< the whole segment: p1 -> first -> (surface) -> second -> p2
  bool mandatory = false;       ///< the straight segment passes through the object
  /// An ellipsoid's: the path over its surface, from the first tangent point to the second,
  /// as the polyline that found it (empty for a sphere or a cylinder, whose path is exact).
  std::vector<Eigen::Vector3d> surface_points;
};

/// The segment @p p1 -> @p p2 (the sphere's frame, centred at 0) over a sphere of
/// @p radius: it wraps when the straight segment passes through the sphere, over the
/// great circle through p1, p2 and the centre; on the shorter side, or, when a quadrant
/// constrains it and not both points lie on that side, on the constrained side. None
/// when it does not wrap, or when a point lies inside the sphere.
std::optional<WrapResultPath> wrapOverSphere(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, double radius,
                                             WrapQuadrant quadrant);

/// The segment over a cylinder of @p radius along z, centred at 0, @p length long: it
/// wraps when the straight segment passes within the radius of the axis (unconstrained);
/// under a quadrant as OpenSim decides (docs/opensim.md). The path is the exact shortest
/// over the infinite cylinder on the chosen side: unrolled, a straight line (a helix on
/// the surface). None when it does not wrap, when a point lies inside, or when both
/// tangent points lie beyond the cylinder's ends.
std::optional<WrapResultPath> wrapOverCylinder(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, double radius,
                                               double length, WrapQuadrant quadrant);

/// The segment over an ellipsoid of semi-axes @p radii (along x, y, z), centred at 0: it
/// wraps when the straight segment passes through it, the way round a sphere would take in
/// the ellipsoid's scaled coordinates (so a quadrant holds it as on a sphere). The path is
/// the shortest over the surface that way round, found numerically: a polyline pulled taut
/// over the surface (its vertices relaxed to their neighbours' midpoint and projected onto
/// the surface where they fall inside), refined from 10 to 522 vertices, the last two
/// levels extrapolated (their error falls as 1/N^2). None when it does not wrap, or when a
/// point lies inside.
std::optional<WrapResultPath> wrapOverEllipsoid(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                                                const Eigen::Vector3d& radii, WrapQuadrant quadrant);

/// The segment over a torus in the z = 0 plane, as OpenSim defines its wrap: the point c
/// of the torus's central circle (@p outer_radius) nearest the segment's line (on the
/// quadrant's side, when one is given), and there a cylinder of the tube's radius
/// (@p inner_radius) along the circle's tangent, held to the side toward the torus's
/// centre: the path through the hole, over the tube's inner side. The path over that
/// cylinder is exact (wrapOverCylinder()); over the torus itself it is exact where the path
/// lies in a meridian plane, and OpenSim's approximation elsewhere.
std::optional<WrapResultPath> wrapOverTorus(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, double inner_radius,
                                            double outer_radius, WrapQuadrant quadrant);

/// The closest point of the ellipsoid's surface to @p p (inside or outside it).
Eigen::Vector3d closestOnEllipsoid(const Eigen::Vector3d& p, const Eigen::Vector3d& radii);

}  // namespace osteoscale
