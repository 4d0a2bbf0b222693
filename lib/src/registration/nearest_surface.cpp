#include "nearest_surface.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace osteoscale::registration_detail {

NearestSurface::NearestSurface(const TriangleMesh& mesh) : mesh_(mesh) {
  cloud_.vertices = &mesh.vertices;
  tree_ = std::make_unique<Tree>(3, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  tree_->buildIndex();
  // The faces around each vertex, by a counting sort of the face corners.
  const auto vertices = static_cast<std::size_t>(mesh.vertexCount());
  ring_start_.assign(vertices + 1, 0);
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    for (int k = 0; k < 3; ++k) {
      ++ring_start_[static_cast<std::size_t>(mesh.faces(k, f)) + 1];
      const double edge = (mesh.vertices.col(mesh.faces(k, f)) - mesh.vertices.col(mesh.faces((k + 1) % 3, f))).norm();
      longest_edge_ = std::max(longest_edge_, edge);
    }
  }
  for (std::size_t v = 1; v <= vertices; ++v) ring_start_[v] += ring_start_[v - 1];
  ring_faces_.resize(ring_start_.back());
  std::vector<std::uint32_t> next(ring_start_.begin(), ring_start_.end() - 1);
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    for (int k = 0; k < 3; ++k) ring_faces_[next[static_cast<std::size_t>(mesh.faces(k, f))]++] = static_cast<std::uint32_t>(f);
  }
}

std::uint32_t NearestSurface::nearestVertex(const Eigen::Vector3d& p, double& distance2) const {
  std::uint32_t nearest = 0;
  nanoflann::KNNResultSet<double, std::uint32_t> result(1);
  result.init(&nearest, &distance2);
  tree_->findNeighbors(result, p.data(), nanoflann::SearchParams());
  return nearest;
}

Eigen::Vector3d NearestSurface::closest(const Eigen::Vector3d& p) const {
  double distance2 = 0.0;
  const std::uint32_t nearest = nearestVertex(p, distance2);
  double best2 = std::numeric_limits<double>::infinity();
  return closestAround(p, nearest, mesh_.vertices.col(nearest), best2);
}

Eigen::Vector3d NearestSurface::exactClosest(const Eigen::Vector3d& p) const {
  double distance2 = 0.0;
  const std::uint32_t nearest = nearestVertex(p, distance2);
  const double radius = std::sqrt(distance2) + longest_edge_;
  std::vector<std::pair<std::uint32_t, double>> within;
  tree_->radiusSearch(p.data(), radius * radius, within, nanoflann::SearchParams(32, 0.0f, false));
  Eigen::Vector3d best = mesh_.vertices.col(nearest);
  double best2 = distance2;
  for (const auto& [vertex, d2] : within) best = closestAround(p, vertex, best, best2);
  return best;
}

Eigen::Vector3d NearestSurface::closestAround(const Eigen::Vector3d& p, std::uint32_t vertex, Eigen::Vector3d best,
                                              double& best2) const {
  best2 = std::min(best2, (best - p).squaredNorm());
  const std::uint32_t nearest = vertex;
  for (std::uint32_t i = ring_start_[nearest]; i < ring_start_[nearest + 1]; ++i) {
    const Eigen::Index f = ring_faces_[i];
    const Eigen::Vector3d q = closestPointOnTriangle(p, mesh_.vertices.col(mesh_.faces(0, f)),
                                                     mesh_.vertices.col(mesh_.faces(1, f)),
                                                     mesh_.vertices.col(mesh_.faces(2, f)));
    const double d2 = (q - p).squaredNorm();
    if (d2 < best2) {
      best2 = d2;
      best = q;
    }
  }
  return best;
}

}  // namespace osteoscale::registration_detail
