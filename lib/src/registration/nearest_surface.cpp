#include "nearest_surface.h"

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
    for (int k = 0; k < 3; ++k) ++ring_start_[static_cast<std::size_t>(mesh.faces(k, f)) + 1];
  }
  for (std::size_t v = 1; v <= vertices; ++v) ring_start_[v] += ring_start_[v - 1];
  ring_faces_.resize(ring_start_.back());
  std::vector<std::uint32_t> next(ring_start_.begin(), ring_start_.end() - 1);
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    for (int k = 0; k < 3; ++k) ring_faces_[next[static_cast<std::size_t>(mesh.faces(k, f))]++] = static_cast<std::uint32_t>(f);
  }
}

Eigen::Vector3d NearestSurface::closest(const Eigen::Vector3d& p) const {
  std::uint32_t nearest = 0;
  double distance2 = 0.0;
  nanoflann::KNNResultSet<double, std::uint32_t> result(1);
  result.init(&nearest, &distance2);
  tree_->findNeighbors(result, p.data(), nanoflann::SearchParams());
  Eigen::Vector3d best = mesh_.vertices.col(nearest);
  double best2 = (best - p).squaredNorm();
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
