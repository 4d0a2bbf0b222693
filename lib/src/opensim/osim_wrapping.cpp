// A path segment over a wrap object (wrapping.h; docs/opensim.md, "Wrapping"). Each
// object's wrap is worked out in a plane where it is exact: the great-circle plane of a
// sphere, and the unrolled surface of a cylinder, on which the shortest path is straight.

#include "osteoscale/opensim/wrapping.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <cctype>
#include <cmath>
#include <functional>

namespace osteoscale {

namespace {

constexpr double kPi = 3.14159265358979323846;

/// @p angle in [0, 2 pi).
double positiveAngle(double angle) {
  angle = std::fmod(angle, 2.0 * kPi);
  return angle < 0.0 ? angle + 2.0 * kPi : angle;
}

int signOf(double value) { return value < 0.0 ? -1 : 1; }

/// One way around a circle of radius r, in a plane, from a point at (d1, angle 0) to one
/// at (d2, angle phi2): the arc between the two tangent points, going counter-clockwise
/// (+1) or clockwise (-1). Negative when the straight line clears the circle that way.
struct Way {
  int direction = 1;
  double arc = 0.0;  ///< radians
  double first = 0.0, second = 0.0;  ///< the tangent points' angles
};

Way wayAround(double d1, double d2, double phi2, double radius, int direction) {
  const double a1 = std::acos(radius / d1), a2 = std::acos(radius / d2);
  Way way;
  way.direction = direction;
  const double span = direction > 0 ? positiveAngle(phi2) : positiveAngle(-phi2);
  way.arc = span - a1 - a2;
  way.first = direction * a1;
  way.second = phi2 - direction * a2;
  return way;
}

/// Which way: the shorter, unless a quadrant constrains it and not both ends lie on its
/// side, when it is the way whose arc's middle lies on that side (the shorter again if
/// both or neither do).
const Way& chooseWay(const Way& ccw, const Way& cw, WrapQuadrant quadrant, bool both_on_side,
                     const std::function<Eigen::Vector3d(double)>& at_angle) {
  const Way& shorter = ccw.arc <= cw.arc ? ccw : cw;
  if (quadrant.axis < 0 || both_on_side) return shorter;
  const auto on_side = [&](const Way& w) {
    return quadrant.sign * at_angle(w.first + w.direction * 0.5 * w.arc)[quadrant.axis] > 0.0;
  };
  const bool ccw_on = on_side(ccw), cw_on = on_side(cw);
  if (ccw_on == cw_on) return shorter;
  return ccw_on ? ccw : cw;
}

bool onSide(const Eigen::Vector3d& p, WrapQuadrant quadrant) {
  return quadrant.axis >= 0 && signOf(p[quadrant.axis]) == quadrant.sign;
}

}  // namespace

WrapQuadrant WrapQuadrant::parse(const std::string& text) {
  std::string t;
  for (char c : text) {
    if (c != ' ' && c != '\t' && c != '\n' && c != '\r') t += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  if (t.empty() || t == "all") return {};
  if (t.size() == 2 && (t[0] == '+' || t[0] == '-') && t[1] >= 'x' && t[1] <= 'z') {
    return {t[1] - 'x', t[0] == '+' ? 1 : -1};
  }
  throw InvalidArgumentError(
      fmt::format("wrap quadrant '{}' is not one of all, +x, -x, +y, -y, +z, -z", text));
}

std::optional<WrapResultPath> wrapOverSphere(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, double radius,
                                             WrapQuadrant quadrant) {
  const double d1 = p1.norm(), d2 = p2.norm();
  if (d1 <= radius || d2 <= radius) return std::nullopt;  // a point inside: OpenSim does not wrap
  // The straight segment must pass through the sphere: both roots of |p1 + t d| = r in (0, 1).
  const Eigen::Vector3d d = p2 - p1;
  const double a = d.squaredNorm(), b = p1.dot(d), c = p1.squaredNorm() - radius * radius;
  const double disc = b * b - a * c;
  if (!(disc > 0.0)) return std::nullopt;
  const double t1 = (-b - std::sqrt(disc)) / a, t2 = (-b + std::sqrt(disc)) / a;
  if (!(t1 > 0.0 && t1 < 1.0 && t2 > 0.0 && t2 < 1.0)) return std::nullopt;
  // The great-circle plane through p1, p2 and the centre, with e1 toward p1.
  const Eigen::Vector3d e1 = p1 / d1;
  Eigen::Vector3d normal = p1.cross(p2);
  if (normal.norm() < 1e-12 * d1 * d2) normal = e1.unitOrthogonal();  // through the centre: any such plane
  normal.normalize();
  const Eigen::Vector3d e2 = normal.cross(e1);
  const double phi2 = std::atan2(p2.dot(e2), p2.dot(e1));
  const auto at_angle = [&](double angle) { return Eigen::Vector3d(radius * (std::cos(angle) * e1 + std::sin(angle) * e2)); };
  const Way ccw = wayAround(d1, d2, phi2, radius, 1), cw = wayAround(d1, d2, phi2, radius, -1);
  const Way& way = chooseWay(ccw, cw, quadrant, onSide(p1, quadrant) && onSide(p2, quadrant), at_angle);
  WrapResultPath path;
  path.first_tangent = at_angle(way.first);
  path.second_tangent = at_angle(way.second);
  path.surface_length = radius * way.arc;
  path.length = std::sqrt(d1 * d1 - radius * radius) + path.surface_length + std::sqrt(d2 * d2 - radius * radius);
  path.mandatory = true;
  return path;
}

std::optional<WrapResultPath> wrapOverCylinder(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, double radius,
                                               double length, WrapQuadrant quadrant) {
  const Eigen::Vector2d q1 = p1.head<2>(), q2 = p2.head<2>();
  const double d1 = q1.norm(), d2 = q2.norm();
  if (d1 <= radius || d2 <= radius) return std::nullopt;  // a point inside the cylinder
  if (quadrant.axis == 2) quadrant = {};  // along the axis: no side to keep to
  // The segment's closest approach to the axis (a line along z): in the xy-plane.
  const Eigen::Vector2d dq = q2 - q1;
  const double t12 = dq.squaredNorm() > 0.0 ? -q1.dot(dq) / dq.squaredNorm() : 0.0;
  const bool through = (q1 + t12 * dq).norm() < radius && t12 > 0.0 && t12 < 1.0;
  const Eigen::Vector3d nearest = p1 + t12 * (p2 - p1);
  bool mandatory = through;
  if (quadrant.axis < 0) {
    if (!through) return std::nullopt;
  } else if (onSide(p1, quadrant) || onSide(p2, quadrant)) {
    // As OpenSim decides: through the cylinder, a wrap; else one when the two points lie on
    // either side and the line passes the cylinder on the wrong side; else none. With
    // neither point on the constrained side, the path is held to it.
    const bool across = signOf(p1[quadrant.axis]) != signOf(p2[quadrant.axis]);
    if (!through && !(across && signOf(nearest[quadrant.axis]) != quadrant.sign)) return std::nullopt;
  }
  const double phi1 = std::atan2(q1.y(), q1.x());
  const double phi2 = positiveAngle(std::atan2(q2.y(), q2.x()) - phi1);
  const auto at_angle = [&](double angle) {
    return Eigen::Vector3d(radius * std::cos(phi1 + angle), radius * std::sin(phi1 + angle), 0.0);
  };
  const Way ccw = wayAround(d1, d2, phi2, radius, 1), cw = wayAround(d1, d2, phi2, radius, -1);
  const Way& way = chooseWay(ccw, cw, quadrant, onSide(p1, quadrant) && onSide(p2, quadrant), at_angle);
  if (!(way.arc > 0.0)) return std::nullopt;  // the line clears the cylinder on that side
  // Unrolled, the shortest path is straight: z grows in proportion to the unrolled distance.
  const double h1 = std::sqrt(d1 * d1 - radius * radius), h2 = std::sqrt(d2 * d2 - radius * radius);
  const double arc = radius * way.arc, unrolled = h1 + arc + h2, rise = p2.z() - p1.z();
  WrapResultPath path;
  path.first_tangent = at_angle(way.first);
  path.first_tangent.z() = p1.z() + rise * h1 / unrolled;
  path.second_tangent = at_angle(way.second);
  path.second_tangent.z() = p1.z() + rise * (h1 + arc) / unrolled;
  const auto beyond = [&](const Eigen::Vector3d& t) { return std::abs(t.z()) > 0.5 * length; };
  if (beyond(path.first_tangent) && beyond(path.second_tangent)) return std::nullopt;
  path.length = std::hypot(unrolled, rise);
  path.surface_length = arc * path.length / unrolled;
  path.mandatory = mandatory;
  return path;
}

}  // namespace osteoscale
