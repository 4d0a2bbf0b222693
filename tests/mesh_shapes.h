#pragma once
// Meshes made in the tests, with known volumes and distances.

#include "osteoscale/meshio/mesh.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>
#include <vector>

namespace osteoscale::testing {

/// An axis-aligned cube of side @p side centred at the origin, faces wound outward.
inline TriangleMesh makeCube(double side) {
  TriangleMesh cube;
  cube.origin = "cube";
  cube.vertices.resize(3, 8);
  for (int i = 0; i < 8; ++i) {
    cube.vertices.col(i) = 0.5 * side * Eigen::Vector3d(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
  }
  cube.faces.resize(3, 12);
  cube.faces << 0, 0, 4, 4, 0, 0, 2, 2, 0, 0, 1, 1,  //
      2, 3, 5, 7, 1, 5, 6, 7, 4, 6, 3, 7,            //
      3, 1, 7, 6, 5, 4, 7, 3, 6, 2, 7, 5;
  return cube;
}

/// A unit-radius icosphere, subdivided @p levels times, scaled by @p radius.
inline TriangleMesh makeSphere(double radius, int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v{{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                 {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f{{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                 {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::make_pair(std::min(a, b), std::max(a, b));
      if (auto it = midpoint.find(key); it != midpoint.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return midpoint[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& tri : f) {
      const int ab = mid(tri(0), tri(1)), bc = mid(tri(1), tri(2)), ca = mid(tri(2), tri(0));
      next.insert(next.end(), {{tri(0), ab, ca}, {tri(1), bc, ab}, {tri(2), ca, bc}, {ab, bc, ca}});
    }
    f = next;
  }
  TriangleMesh sphere;
  sphere.origin = "sphere";
  sphere.vertices.resize(3, static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) sphere.vertices.col(static_cast<Eigen::Index>(i)) = radius * v[i];
  sphere.faces.resize(3, static_cast<Eigen::Index>(f.size()));
  for (std::size_t i = 0; i < f.size(); ++i) sphere.faces.col(static_cast<Eigen::Index>(i)) = f[i];
  return sphere;
}

}  // namespace osteoscale::testing
