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
    for (int k = 0; k < 3; ++k) ++ring_start_[static_cast<std::size_t>(mesh.faces(k, f)) + 1];
  }
  vertex_normals_ = Eigen::Matrix3Xd::Zero(3, mesh.vertexCount());
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f));
    const Eigen::Vector3d area_normal = (mesh.vertices.col(mesh.faces(1, f)) - a).cross(mesh.vertices.col(mesh.faces(2, f)) - a);
    for (int k = 0; k < 3; ++k) vertex_normals_.col(mesh.faces(k, f)) += area_normal;
  }
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
    const double length = vertex_normals_.col(v).norm();
    if (length > 0.0) vertex_normals_.col(v) /= length;
  }
  face_centres_.resize(3, mesh.faceCount());
  face_radii_.resize(mesh.faceCount());
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    const Eigen::Vector3d centre = (mesh.vertices.col(mesh.faces(0, f)) + mesh.vertices.col(mesh.faces(1, f)) +
                                    mesh.vertices.col(mesh.faces(2, f))) / 3.0;
    double radius = 0.0;
    for (int k = 0; k < 3; ++k) radius = std::max(radius, (mesh.vertices.col(mesh.faces(k, f)) - centre).norm());
    face_centres_.col(f) = centre;
    face_radii_(f) = radius;
    largest_face_radius_ = std::max(largest_face_radius_, radius);
  }
  face_cloud_.vertices = &face_centres_;
  face_tree_ = std::make_unique<Tree>(3, face_cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(32));
  face_tree_->buildIndex();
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

Eigen::Vector3d NearestSurface::closest(const Eigen::Vector3d& p, Eigen::Index* face) const {
  double distance2 = 0.0;
  const std::uint32_t nearest = nearestVertex(p, distance2);
  double best2 = std::numeric_limits<double>::infinity();
  if (face != nullptr) *face = -1;
  return closestAround(p, nearest, mesh_.vertices.col(nearest), best2, face);
}

Eigen::Vector3d NearestSurface::faceNormal(Eigen::Index face) const {
  const Eigen::Vector3d a = mesh_.vertices.col(mesh_.faces(0, face));
  const Eigen::Vector3d n = (mesh_.vertices.col(mesh_.faces(1, face)) - a).cross(mesh_.vertices.col(mesh_.faces(2, face)) - a);
  const double length = n.norm();
  return length > 0.0 ? Eigen::Vector3d(n / length) : Eigen::Vector3d::Zero();
}

namespace {

/// A nanoflann result set that measures each face as the search reaches its centre and
/// narrows the search as the best point improves: one walk of the face-centre tree, from
/// the leaf holding p outwards, instead of a nearest-vertex search and then a radius
/// search at a first bound.
template <typename TryFace>
class ClosestFaceSearch {
 public:
  using DistanceType = double;
  using IndexType = std::uint32_t;
  ClosestFaceSearch(double largest_face_radius, TryFace try_face)
      : largest_face_radius_(largest_face_radius), try_face_(try_face) {}
  std::size_t size() const { return 1; }
  bool full() const { return true; }
  bool addPoint(double to_centre2, std::uint32_t face) {
    if (try_face_(face, std::sqrt(to_centre2), best2_)) {
      const double reach = std::sqrt(best2_) + largest_face_radius_;
      worst_ = reach * reach;
    }
    return true;
  }
  /// A face centre farther than the best distance plus the largest face's ball radius
  /// cannot hold a closer point.
  double worstDist() const { return worst_; }

 private:
  double largest_face_radius_;
  TryFace try_face_;
  double best2_ = std::numeric_limits<double>::infinity();
  double worst_ = std::numeric_limits<double>::infinity();
};

}  // namespace

Eigen::Vector3d NearestSurface::exactClosest(const Eigen::Vector3d& p) const {
  if (mesh_.faceCount() == 0) {
    double distance2 = 0.0;
    return mesh_.vertices.col(nearestVertex(p, distance2));
  }
  Eigen::Vector3d best = mesh_.vertices.col(mesh_.faces(0, 0));
  const auto try_face = [&](std::uint32_t face, double to_centre, double& best2) {
    return tryFace(p, face, to_centre, best, best2);
  };
  ClosestFaceSearch<decltype(try_face)> search(largest_face_radius_, try_face);
  face_tree_->findNeighbors(search, p.data(), nanoflann::SearchParams());
  return best;
}

Eigen::Vector3d NearestSurface::closestAround(const Eigen::Vector3d& p, std::uint32_t vertex, Eigen::Vector3d best,
                                              double& best2, Eigen::Index* best_face) const {
  best2 = std::min(best2, (best - p).squaredNorm());
  const std::uint32_t nearest = vertex;
  for (std::uint32_t i = ring_start_[nearest]; i < ring_start_[nearest + 1]; ++i) {
    const Eigen::Index f = ring_faces_[i];
    if (tryFace(p, f, (face_centres_.col(f) - p).norm(), best, best2) && best_face != nullptr) *best_face = f;
  }
  return best;
}

bool NearestSurface::tryFace(const Eigen::Vector3d& p, Eigen::Index face, double to_centre, Eigen::Vector3d& best,
                             double& best2) const {
  const double to_ball = to_centre - face_radii_(face);
  if (to_ball > 0.0 && to_ball * to_ball >= best2) return false;  // the face lies outside the best distance
  const Eigen::Vector3d q = closestPointOnTriangle(p, mesh_.vertices.col(mesh_.faces(0, face)),
                                                   mesh_.vertices.col(mesh_.faces(1, face)),
                                                   mesh_.vertices.col(mesh_.faces(2, face)));
  const double q2 = (q - p).squaredNorm();
  if (!(q2 < best2)) return false;
  best2 = q2;
  best = q;
  return true;
}

}  // namespace osteoscale::registration_detail
