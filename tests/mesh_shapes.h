#pragma once
// Meshes made in the tests, with known volumes and distances.

#include "osteoscale/mesh.h"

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

}  // namespace osteoscale::testing
