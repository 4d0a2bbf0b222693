// Wrapping over spheres and cylinders against a brute-force twin: a polyline pulled taut
// around the object (each vertex moved to its neighbours' midpoint, then pushed out of the
// object), which knows nothing of tangent points, great circles or unrolled helices.

#include "osteoscale/opensim/wrapping.h"

#include <gtest/gtest.h>

#include "test_support.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

namespace osteoscale {
namespace {

/// The length of the taut string from @p a to @p b around a convex object, started on the
/// side of @p via (a point outside the object), @p push moving a point out of the object.
double tautString(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& via,
                  const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& push) {
  constexpr int kVertices = 240;
  std::vector<Eigen::Vector3d> x(kVertices + 2);
  for (int i = 0; i <= kVertices + 1; ++i) {  // a -> via -> b, as two straight legs
    const double t = 2.0 * i / (kVertices + 1);
    x[i] = t <= 1.0 ? Eigen::Vector3d(a + t * (via - a)) : Eigen::Vector3d(via + (t - 1.0) * (b - via));
  }
  for (int sweep = 0; sweep < 60000; ++sweep) {
    for (int i = 1; i <= kVertices; ++i) x[i] = push(0.5 * (x[i - 1] + x[i + 1]));
  }
  double length = 0.0;
  for (int i = 0; i <= kVertices; ++i) length += (x[i + 1] - x[i]).norm();
  return length;
}

Eigen::Vector3d outOfSphere(const Eigen::Vector3d& p, double r) { return p.norm() < r ? Eigen::Vector3d(r * p.normalized()) : p; }

Eigen::Vector3d outOfCylinder(const Eigen::Vector3d& p, double r) {
  const double d = p.head<2>().norm();
  if (d >= r) return p;
  return {r * p.x() / d, r * p.y() / d, p.z()};
}

/// A point on the side the wrap took, well outside the object.
Eigen::Vector3d sideOf(const WrapResultPath& path, double r, bool cylinder) {
  Eigen::Vector3d mid = 0.5 * (path.first_tangent + path.second_tangent);
  if (cylinder) {
    const double z = mid.z();
    mid.z() = 0.0;
    return Eigen::Vector3d(3.0 * r * mid.normalized() + Eigen::Vector3d(0, 0, z));
  }
  return 3.0 * r * mid.normalized();
}

TEST(Wrapping, ASphereWrapIsTheShortestPathOverIt) {
  std::mt19937_64 rng(17);
  std::normal_distribution<double> gauss(0.0, 1.0);
  int wrapped = 0;
  for (int trial = 0; trial < 40 && wrapped < 8; ++trial) {
    const double r = 0.03;
    Eigen::Vector3d a = testing::draw3(gauss, rng), b = -a + 0.3 * testing::draw3(gauss, rng);
    a *= 0.08;
    b *= 0.08;
    const auto path = wrapOverSphere(a, b, r, {});
    if (!path) continue;
    ++wrapped;
    const double twin = tautString(a, b, sideOf(*path, r, false), [&](const Eigen::Vector3d& p) { return outOfSphere(p, r); });
    EXPECT_NEAR(path->length / twin, 1.0, 1e-5) << trial;  // the twin is within 2.3e-6
    EXPECT_NEAR(path->first_tangent.norm(), r, 1e-15);
    EXPECT_NEAR((path->first_tangent - a).dot(path->first_tangent), 0.0, 1e-15);  // tangent there
  }
  EXPECT_EQ(wrapped, 8);
}

TEST(Wrapping, ACylinderWrapIsTheShortestPathOverIt) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  int wrapped = 0;
  for (int trial = 0; trial < 60 && wrapped < 8; ++trial) {
    const double r = 0.02;
    // Declarators are sequenced: one order whatever the compiler (randomDraws()).
    const double az = uniform(rng), ax = uniform(rng), bz = uniform(rng), bx = uniform(rng);
    const Eigen::Vector3d a(0.07 * ax, -0.08, 0.05 * az);
    const Eigen::Vector3d b(0.07 * bx, 0.08, 0.05 * bz);
    const auto path = wrapOverCylinder(a, b, r, 1.0, {});
    if (!path) continue;
    ++wrapped;
    const double twin =
        tautString(a, b, sideOf(*path, r, true), [&](const Eigen::Vector3d& p) { return outOfCylinder(p, r); });
    EXPECT_NEAR(path->length / twin, 1.0, 1e-5) << trial;  // the twin is within 2.3e-6
    EXPECT_NEAR(path->first_tangent.head<2>().norm(), r, 1e-15);
  }
  EXPECT_EQ(wrapped, 8);
}

TEST(Wrapping, ASegmentThatMissesOrStartsInsideDoesNotWrap) {
  EXPECT_FALSE(wrapOverSphere({-0.1, 0.05, 0}, {0.1, 0.05, 0}, 0.03, {}));  // passes 5 cm off a 3 cm sphere
  EXPECT_FALSE(wrapOverSphere({-0.01, 0, 0}, {0.1, 0.01, 0}, 0.03, {}));   // starts inside
  EXPECT_TRUE(wrapOverSphere({-0.1, 0.01, 0}, {0.1, 0.01, 0}, 0.03, {}));
  EXPECT_FALSE(wrapOverCylinder({-0.1, 0.05, 0}, {0.1, 0.05, 0}, 0.03, 1.0, {}));
  EXPECT_FALSE(wrapOverCylinder({-0.1, 0.01, 0.9}, {0.1, 0.01, 0.9}, 0.03, 1.0, {}));  // beyond the cylinder's end
  EXPECT_TRUE(wrapOverCylinder({-0.1, 0.01, 0.4}, {0.1, 0.01, 0.4}, 0.03, 1.0, {}));
}

TEST(Wrapping, AQuadrantHoldsThePathToItsSide) {
  // Both points below the cylinder (y < 0) and the line clear of it: free, no wrap; held
  // to +y, the path goes over the top, the long way, as OpenSim holds it.
  const Eigen::Vector3d a(-0.1, -0.04, 0.0), b(0.1, -0.04, 0.0);
  EXPECT_FALSE(wrapOverCylinder(a, b, 0.03, 1.0, {}));
  const auto held = wrapOverCylinder(a, b, 0.03, 1.0, WrapQuadrant::parse("+y"));
  ASSERT_TRUE(held);
  EXPECT_GT(held->first_tangent.y(), -0.04);
  const double twin =
      tautString(a, b, {0.0, 0.09, 0.0}, [&](const Eigen::Vector3d& p) { return outOfCylinder(p, 0.03); });
  EXPECT_NEAR(held->length / twin, 1.0, 1e-4);
  // A line through the cylinder, both points on the free side, with the quadrant -y: the
  // shorter way around, which is the -y one.
  const auto through = wrapOverCylinder({-0.1, -0.01, 0}, {0.1, -0.01, 0}, 0.03, 1.0, WrapQuadrant::parse("-y"));
  ASSERT_TRUE(through);
  EXPECT_LT(0.5 * (through->first_tangent + through->second_tangent).y(), 0.0);
  // Held to +y instead, the same line goes over the top.
  const auto over = wrapOverCylinder({-0.1, -0.01, 0}, {0.1, -0.01, 0}, 0.03, 1.0, WrapQuadrant::parse("+y"));
  ASSERT_TRUE(over);
  EXPECT_GT(0.5 * (over->first_tangent + over->second_tangent).y(), 0.0);
  EXPECT_GT(over->length, through->length);
  EXPECT_THROW(WrapQuadrant::parse("up"), std::exception);
  // OpenSim's unsigned spelling is the positive side, in either case.
  EXPECT_EQ(WrapQuadrant::parse("y").axis, 1);
  EXPECT_EQ(WrapQuadrant::parse("Y").sign, 1);
  EXPECT_EQ(WrapQuadrant::parse("-Z").axis, 2);
  EXPECT_EQ(WrapQuadrant::parse("-Z").sign, -1);
}

TEST(Wrapping, AnEllipsoidOfEqualRadiiIsTheSphere) {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> gauss(0.0, 1.0);
  int wrapped = 0;
  for (int trial = 0; trial < 40 && wrapped < 4; ++trial) {
    Eigen::Vector3d a = testing::draw3(gauss, rng), b = -a + 0.3 * testing::draw3(gauss, rng);
    a *= 0.08;
    b *= 0.08;
    const auto sphere = wrapOverSphere(a, b, 0.03, {});
    if (!sphere) continue;
    ++wrapped;
    const auto ellipsoid = wrapOverEllipsoid(a, b, Eigen::Vector3d::Constant(0.03), {});
    ASSERT_TRUE(ellipsoid);
    EXPECT_NEAR(ellipsoid->length / sphere->length, 1.0, 1e-7) << trial;
  }
  EXPECT_EQ(wrapped, 4);
}

TEST(Wrapping, AnEllipsoidWrapDoesNotDependOnTheUnit) {
  // The same ellipsoid and points in micrometres and in kilometres: the same length, to the
  // tolerance of the search (its projections are relative to the radii).
  const Eigen::Vector3d radii(0.025, 0.025, 0.06), p1(-0.08, 0.004, -0.03), p2(0.07, 0.006, 0.05);
  const double metres = wrapOverEllipsoid(p1, p2, radii, {})->length;
  for (double unit : {1e-6, 1e3}) {
    EXPECT_NEAR(wrapOverEllipsoid(unit * p1, unit * p2, unit * radii, {})->length / (unit * metres), 1.0, 1e-9) << unit;
  }
}

TEST(Wrapping, AnEllipsoidWrapIsAGeodesicByClairautsRelation) {
  // On a surface of revolution a geodesic keeps r sin(psi) constant (Clairaut): r the
  // distance from the axis, psi the angle to the meridian. An ellipsoid with radii (a, a, c)
  // is one; the wrapped part of the path must keep it, and the straight parts meet the
  // surface tangentially. Checked on the polyline itself, found independently of it.
  const Eigen::Vector3d radii(0.025, 0.025, 0.06);
  const Eigen::Vector3d p1(-0.08, 0.004, -0.03), p2(0.07, 0.006, 0.05);
  const auto path = wrapOverEllipsoid(p1, p2, radii, {});
  ASSERT_TRUE(path);
  // The exact shortest path is no longer than a taut string on the same side, and no
  // shorter than the straight line.
  const double twin = tautString(p1, p2, sideOf(*path, 0.03, false), [&](const Eigen::Vector3d& p) {
    return p.cwiseQuotient(radii).squaredNorm() < 1.0 ? closestOnEllipsoid(p, radii) : p;
  });
  EXPECT_NEAR(path->length / twin, 1.0, 1e-5);
  EXPECT_GT(path->length, (p2 - p1).norm() + 1e-3);
  // Clairaut along the wrapped part: r sin(psi) = r (t . e_phi) is one constant (it holds
  // to 1.0e-6 of itself here; the plane section the search starts from varies by far more).
  const std::vector<Eigen::Vector3d>& on = path->surface_points;
  ASSERT_GT(on.size(), 50u);
  std::vector<double> clairaut;
  for (std::size_t i = 1; i + 1 < on.size(); ++i) {
    const Eigen::Vector3d t = (on[i + 1] - on[i - 1]).normalized();
    const double r = on[i].head<2>().norm();
    const Eigen::Vector3d parallel(-on[i].y() / r, on[i].x() / r, 0.0);
    clairaut.push_back(r * t.dot(parallel));
  }
  const auto [low, high] = std::minmax_element(clairaut.begin(), clairaut.end());
  EXPECT_LT(*high - *low, 1e-5 * std::abs(clairaut.front())) << *low << " .. " << *high;
  // The path does turn round the axis: Clairaut's constant is not zero.
  EXPECT_GT(std::abs(clairaut.front()), 0.002);
  // Tangency, to the polyline's resolution: the straight parts lie in the tangent planes.
  const auto normal = [&](const Eigen::Vector3d& x) { return x.cwiseQuotient(radii.cwiseProduct(radii)).normalized(); };
  EXPECT_NEAR(normal(path->first_tangent).dot((path->first_tangent - p1).normalized()), 0.0, 1e-2);
  EXPECT_NEAR(normal(path->second_tangent).dot((p2 - path->second_tangent).normalized()), 0.0, 1e-2);
}

/// The closest point of a torus's surface (tube radius r about the circle of radius R in
/// z = 0) to p: through the nearest point of the circle.
Eigen::Vector3d outOfTorus(const Eigen::Vector3d& p, double r, double R) {
  const Eigen::Vector3d on_circle(R * p.x() / p.head<2>().norm(), R * p.y() / p.head<2>().norm(), 0.0);
  const Eigen::Vector3d off = p - on_circle;
  return off.norm() < r ? Eigen::Vector3d(on_circle + r * off.normalized()) : p;
}

TEST(Wrapping, ATorusWrapsThroughItsHoleOverTheTubesInnerSide) {
  // A path through the hole in a meridian plane (y = 0), 5 mm from the tube's centre line on
  // the inside: by symmetry the shortest path over the torus stays in that plane, where
  // OpenSim's local cylinder is exact, so the taut string over the torus itself must agree.
  const double r = 0.01, R = 0.05;
  const Eigen::Vector3d p1(0.045, 0.0, 0.05), p2(0.045, 0.0, -0.05);
  const auto path = wrapOverTorus(p1, p2, r, R, {});
  ASSERT_TRUE(path);
  EXPECT_LT(0.5 * (path->first_tangent + path->second_tangent).x(), 0.05);  // over the inner side
  const double twin = tautString(p1, p2, {0.02, 0.0, 0.0}, [&](const Eigen::Vector3d& p) { return outOfTorus(p, r, R); });
  EXPECT_NEAR(path->length / twin, 1.0, 1e-5);
  EXPECT_GT(path->length, (p2 - p1).norm() + 1e-4);
  // Through the hole, clear of the tube: no wrap.
  EXPECT_FALSE(wrapOverTorus({0.02, 0.0, 0.05}, {0.02, 0.0, -0.05}, r, R, {}));
}

}  // namespace
}  // namespace osteoscale
