#include "osteoscale/mesh.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <map>
#include <utility>

namespace osteoscale {

double signedVolume(const TriangleMesh& mesh) {
  double six_volume = 0.0;
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f));
    const Eigen::Vector3d b = mesh.vertices.col(mesh.faces(1, f));
    const Eigen::Vector3d c = mesh.vertices.col(mesh.faces(2, f));
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

MeshDiagnostics diagnoseMesh(const TriangleMesh& mesh) {
  MeshDiagnostics d;
  d.vertices = mesh.vertexCount();
  d.faces = mesh.faceCount();
  if (d.vertices > 0) {
    d.bounds_min = mesh.vertices.rowwise().minCoeff();
    d.bounds_max = mesh.vertices.rowwise().maxCoeff();
  }
  // Edge use counts, undirected.
  std::map<std::pair<int, int>, int> edge_uses;
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f));
    const Eigen::Vector3d b = mesh.vertices.col(mesh.faces(1, f));
    const Eigen::Vector3d c = mesh.vertices.col(mesh.faces(2, f));
    if ((b - a).cross(c - a).norm() == 0.0) ++d.degenerate_faces;
    for (int k = 0; k < 3; ++k) {
      const int u = mesh.faces(k, f);
      const int v = mesh.faces((k + 1) % 3, f);
      ++edge_uses[{std::min(u, v), std::max(u, v)}];
    }
  }
  for (const auto& [edge, uses] : edge_uses) {
    if (uses == 1) ++d.boundary_edges;
    if (uses > 2) ++d.non_manifold_edges;
  }
  d.signed_volume = signedVolume(mesh);
  return d;
}

TriangleMesh transformMesh(const TriangleMesh& mesh, const SimilarityTransform& transform) {
  TriangleMesh out = mesh;
  out.vertices = transform.apply(mesh.vertices);
  if (transform.determinant() < 0.0) out.faces.row(1).swap(out.faces.row(2));  // keep normals outward
  return out;
}

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c) {
  // Voronoi regions of the vertices, then the edges, then the face (Ericson 5.1.5).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + (d1 / (d1 - d3)) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denominator = va + vb + vc;
  if (!(denominator > 0.0)) {  // a degenerate triangle: the closest of its edges
    Eigen::Vector3d best = a;
    for (const auto& [s, t] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) {
      const Eigen::Vector3d e = t - s;
      const double length2 = e.squaredNorm();
      const double u = length2 > 0.0 ? std::clamp((p - s).dot(e) / length2, 0.0, 1.0) : 0.0;
      const Eigen::Vector3d q = s + u * e;
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    }
    return best;
  }
  return a + ab * (vb / denominator) + ac * (vc / denominator);
}

SurfacePoint closestSurfacePoint(const TriangleMesh& mesh, const Eigen::Vector3d& point) {
  if (mesh.faceCount() == 0) {
    throw InvalidArgumentError(fmt::format("mesh '{}' has no faces to measure a distance to", mesh.origin));
  }
  SurfacePoint best;
  double best2 = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const Eigen::Vector3d q = closestPointOnTriangle(point, mesh.vertices.col(mesh.faces(0, f)),
                                                     mesh.vertices.col(mesh.faces(1, f)),
                                                     mesh.vertices.col(mesh.faces(2, f)));
    const double d2 = (q - point).squaredNorm();
    if (d2 < best2) {
      best2 = d2;
      best.position = q;
      best.face = f;
    }
  }
  best.distance = std::sqrt(best2);
  return best;
}

std::vector<LandmarkSurfaceDistance> landmarkSurfaceDistances(const TriangleMesh& mesh, const LandmarkSet& set,
                                                              double threshold) {
  std::vector<LandmarkSurfaceDistance> distances;
  const SurfaceIndex index(mesh);
  for (const Landmark& landmark : set.landmarks) {
    LandmarkSurfaceDistance d;
    d.name = landmark.name;
    d.weight = landmark.weight;
    d.position = landmark.position;
    if (landmark.position.allFinite()) {
      const SurfacePoint surface = index.closest(landmark.position);
      d.surface_point = surface.position;
      d.distance = surface.distance;
      d.far = d.distance > threshold && expectedOnSurface(landmark);
    } else {
      d.surface_point.setConstant(std::numeric_limits<double>::quiet_NaN());
      d.distance = std::numeric_limits<double>::quiet_NaN();
    }
    distances.push_back(d);
  }
  return distances;
}

LandmarkSet snapLandmarks(const TriangleMesh& mesh, const LandmarkSet& set) {
  LandmarkSet snapped = set;
  const SurfaceIndex index(mesh);
  for (Landmark& landmark : snapped.landmarks) {
    if (landmark.position.allFinite()) landmark.position = index.closest(landmark.position).position;
  }
  return snapped;
}

}  // namespace osteoscale
