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
  // OpenSim reads an unsigned axis as the positive side ("y" is "+y"); Rajagopal2015's
  // BF_at_gastroc_r is written so.
  if (t.size() == 1 && t[0] >= 'x' && t[0] <= 'z') return {t[0] - 'x', 1};
  if (t.size() == 2 && (t[0] == '+' || t[0] == '-') && t[1] >= 'x' && t[1] <= 'z') {
    return {t[1] - 'x', t[0] == '+' ? 1 : -1};
  }
  throw InvalidArgumentError(
      fmt::format("wrap quadrant '{}' is not one of all, +x, -x, +y, -y, +z, -z (or x, y, z for +)", text));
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

namespace {

/// The distance from the line point p to the circle of radius r in the z = 0 plane.
double distanceToCircle(const Eigen::Vector3d& p, double r) { return std::hypot(p.head<2>().norm() - r, p.z()); }

/// The line's points nearest the circle: each local minimum of the distance along it,
/// bracketed on a fine grid and refined by golden section.
std::vector<Eigen::Vector3d> nearestLinePoints(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, double r) {
  const Eigen::Vector3d n = (p2 - p1).normalized();
  const double reach = p1.norm() + (p2 - p1).norm() + 2.0 * r;
  constexpr int kGrid = 800;
  const auto at = [&](double u) { return Eigen::Vector3d(p1 + u * n); };
  const auto f = [&](double u) { return distanceToCircle(at(u), r); };
  std::vector<Eigen::Vector3d> minima;
  const double step = 2.0 * reach / kGrid;
  for (int k = 1; k < kGrid; ++k) {
    const double u = -reach + k * step;
    if (!(f(u) <= f(u - step) && f(u) <= f(u + step))) continue;
    double a = u - step, b = u + step;
    const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int it = 0; it < 200 && b - a > 1e-15 * reach; ++it) {
      const double c = b - golden * (b - a), d = a + golden * (b - a);
      (f(c) < f(d) ? b : a) = f(c) < f(d) ? d : c;
    }
    minima.push_back(at(0.5 * (a + b)));
  }
  return minima;
}

}  // namespace

std::optional<WrapResultPath> wrapOverTorus(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, double inner_radius,
                                            double outer_radius, WrapQuadrant quadrant) {
  if ((p2 - p1).norm() == 0.0) return std::nullopt;
  // The circle point nearest the line: the nearest of the line's local minima, or, held to
  // a quadrant, the nearest on its side (none there: no wrap), as OpenSim picks it.
  const Eigen::Vector3d* best = nullptr;
  const std::vector<Eigen::Vector3d> candidates = nearestLinePoints(p1, p2, outer_radius);
  for (const Eigen::Vector3d& c : candidates) {
    if (quadrant.axis >= 0 && signOf(c[quadrant.axis]) != quadrant.sign) continue;
    if (best == nullptr || distanceToCircle(c, outer_radius) < distanceToCircle(*best, outer_radius)) best = &c;
  }
  if (best == nullptr || best->head<2>().norm() == 0.0) return std::nullopt;
  const Eigen::Vector3d centre(outer_radius * best->x() / best->head<2>().norm(),
                               outer_radius * best->y() / best->head<2>().norm(), 0.0);
  // The cylinder's frame: x toward the torus's centre, y = -z, its axis z = x cross y along
  // the circle's tangent.
  Eigen::Matrix3d rows;
  rows.row(0) = -centre.normalized().transpose();
  rows.row(1) = Eigen::RowVector3d(0.0, 0.0, -1.0);
  rows.row(2) = rows.row(0).cross(rows.row(1));
  constexpr double kCylinderLength = 10000.0;  // metres: OpenSim's, without ends in practice
  std::optional<WrapResultPath> path = wrapOverCylinder(rows * (p1 - centre), rows * (p2 - centre), inner_radius,
                                                        kCylinderLength, WrapQuadrant{0, 1});
  if (!path) return std::nullopt;
  path->first_tangent = rows.transpose() * path->first_tangent + centre;
  path->second_tangent = rows.transpose() * path->second_tangent + centre;
  path->mandatory = false;  // OpenSim's torus never claims a segment
  return path;
}

Eigen::Vector3d closestOnEllipsoid(const Eigen::Vector3d& p, const Eigen::Vector3d& radii) {
  // The closest point is x_i = a_i^2 p_i / (a_i^2 + t), t the root of
  // g(t) = sum (a_i p_i / (a_i^2 + t))^2 - 1 beyond -min a_i^2 (Eberly, "Distance from a point
  // to an ellipse, an ellipsoid"): g falls monotonically there, so bisection brackets it.
  const Eigen::Vector3d a2 = radii.cwiseProduct(radii);
  const auto g = [&](double t) {
    double sum = 0.0;
    for (int i = 0; i < 3; ++i) sum += std::pow(radii[i] * p[i] / (a2[i] + t), 2);
    return sum - 1.0;
  };
  double low = -a2.minCoeff(), high = -a2.minCoeff() + 1.0;
  while (g(high) > 0.0) high = -a2.minCoeff() + 2.0 * (high + a2.minCoeff());
  // To a tolerance relative to the radii squared, so that the unit does not matter.
  for (int k = 0; k < 200 && high - low > 1e-15 * (a2.minCoeff() + std::abs(high)); ++k) {
    const double mid = 0.5 * (low + high);
    (g(mid) > 0.0 ? low : high) = mid;
  }
  const double t = 0.5 * (low + high);
  return {a2[0] * p[0] / (a2[0] + t), a2[1] * p[1] / (a2[1] + t), a2[2] * p[2] / (a2[2] + t)};
}

namespace {

bool insideEllipsoid(const Eigen::Vector3d& p, const Eigen::Vector3d& radii) {
  return p.cwiseQuotient(radii).squaredNorm() < 1.0;
}

double polylineLength(const std::vector<Eigen::Vector3d>& x) {
  double length = 0.0;
  for (std::size_t i = 0; i + 1 < x.size(); ++i) length += (x[i + 1] - x[i]).norm();
  return length;
}

/// Gauss-Seidel sweeps of the taut string: each inner vertex to its neighbours' midpoint,
/// onto the surface where that falls inside, until the length settles.
void pullTaut(std::vector<Eigen::Vector3d>& x, const Eigen::Vector3d& radii) {
  double previous = polylineLength(x);
  // Each level starts from the coarser one's path, so a few thousand sweeps settle it; the
  // cap bounds the cost of a path that will not settle (it is then as taut as it got).
  const std::size_t sweeps = std::min<std::size_t>(4 * x.size() * x.size(), 50000);
  for (std::size_t sweep = 0; sweep < sweeps; ++sweep) {
    for (std::size_t i = 1; i + 1 < x.size(); ++i) {
      const Eigen::Vector3d mid = 0.5 * (x[i - 1] + x[i + 1]);
      x[i] = insideEllipsoid(mid, radii) ? closestOnEllipsoid(mid, radii) : mid;
    }
    if (sweep % 16 == 15) {
      const double length = polylineLength(x);
      if (std::abs(previous - length) < 1e-13 * length) break;
      previous = length;
    }
  }
}

}  // namespace

std::optional<WrapResultPath> wrapOverEllipsoid(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                                                const Eigen::Vector3d& radii, WrapQuadrant quadrant) {
  if (insideEllipsoid(p1, radii) || insideEllipsoid(p2, radii)) return std::nullopt;
  // In the ellipsoid's scaled coordinates it is the unit sphere: the same decision, and a
  // start on the surface the chosen way round.
  const Eigen::Vector3d s1 = p1.cwiseQuotient(radii), s2 = p2.cwiseQuotient(radii);
  const std::optional<WrapResultPath> sphere = wrapOverSphere(s1, s2, 1.0, quadrant);
  if (!sphere) return std::nullopt;
  const Eigen::Vector3d t1 = sphere->first_tangent, t2 = sphere->second_tangent;
  const Eigen::Vector3d axis = t1.cross(t2).norm() > 1e-12 ? t1.cross(t2).normalized() : t1.unitOrthogonal();
  const double angle = sphere->surface_length;  // the unit sphere's arc, radians
  // p1, then the arc from t1 to t2 (mapped back), then p2.
  constexpr int kStart = 8;
  std::vector<Eigen::Vector3d> x{p1};
  for (int k = 0; k <= kStart; ++k) {
    const Eigen::Vector3d on_sphere = Eigen::AngleAxisd(angle * k / kStart, axis) * t1;
    x.push_back(on_sphere.cwiseProduct(radii));
  }
  x.push_back(p2);
  // The sphere's arc may turn the other way about t1 x t2 (a long wrap): follow its sense.
  if ((Eigen::AngleAxisd(angle, axis) * t1 - t2).norm() > 1e-9) {
    for (int k = 0; k <= kStart; ++k) x[1 + k] = (Eigen::AngleAxisd(-angle * k / kStart, axis) * t1).cwiseProduct(radii);
  }
  double coarse = 0.0, fine = 0.0;
  for (int level = 0; level < 7; ++level) {  // 10 -> 522 vertices
    pullTaut(x, radii);
    coarse = fine;
    fine = polylineLength(x);
    std::vector<Eigen::Vector3d> refined{x.front()};
    for (std::size_t i = 0; i + 1 < x.size(); ++i) {
      const Eigen::Vector3d mid = 0.5 * (x[i] + x[i + 1]);
      refined.push_back(insideEllipsoid(mid, radii) ? closestOnEllipsoid(mid, radii) : mid);
      refined.push_back(x[i + 1]);
    }
    if (level + 1 < 7) x = std::move(refined);
  }
  // The first and last vertices that touch the surface are the tangent points.
  const auto on_surface = [&](const Eigen::Vector3d& p) { return std::abs(p.cwiseQuotient(radii).squaredNorm() - 1.0) < 1e-9; };
  std::size_t first = 1, last = x.size() - 2;
  while (first < last && !on_surface(x[first])) ++first;
  while (last > first && !on_surface(x[last])) --last;
  WrapResultPath path;
  path.first_tangent = x[first];
  path.second_tangent = x[last];
  path.length = fine + (fine - coarse) / 3.0;  // Richardson: the polyline's error is O(1/N^2)
  path.surface_length = path.length - (x[first] - p1).norm() - (p2 - x[last]).norm();
  path.mandatory = true;
  path.surface_points.assign(x.begin() + static_cast<std::ptrdiff_t>(first), x.begin() + static_cast<std::ptrdiff_t>(last) + 1);
  return path;
}

}  // namespace osteoscale
