#include "nearest_surface.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace osteoscale::registration_detail {

namespace {

/// The Morton (Z-order) key of @p p in the box [@p low, @p low + @p size]: 10 bits an
/// axis, interleaved, so that points near in space are mostly near in the key.
std::uint32_t mortonKey(const Eigen::Vector3d& p, const Eigen::Vector3d& low, const Eigen::Vector3d& size) {
  std::uint32_t key = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const double unit = size(axis) > 0.0 ? (p(axis) - low(axis)) / size(axis) : 0.0;
    const auto cell = static_cast<std::uint32_t>(std::clamp(unit * 1023.0, 0.0, 1023.0));
    for (int bit = 0; bit < 10; ++bit) key |= ((cell >> bit) & 1U) << (3 * bit + axis);
  }
  return key;
}

/// The indices of the columns of @p points in Z-order (ties by index).
std::vector<std::uint32_t> zOrder(const Eigen::Matrix3Xd& points) {
  std::vector<std::uint32_t> order(static_cast<std::size_t>(points.cols()));
  if (points.cols() == 0) return order;
  const Eigen::Vector3d low = points.rowwise().minCoeff(), size = points.rowwise().maxCoeff() - low;
  // Key and index in one integer: one plain sort, and no two equal.
  std::vector<std::uint64_t> keyed(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    keyed[i] = (std::uint64_t{mortonKey(points.col(static_cast<Eigen::Index>(i)), low, size)} << 32) | i;
  }
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(keyed[i]);
  return order;
}

}  // namespace

NearestSurface::NearestSurface(const TriangleMesh& mesh) : mesh_(mesh) {
  // The vertex tree over a copy of the vertices in Z-order, so that a leaf's vertices lie
  // together in memory as they do in space.
  vertex_z_order_ = zOrder(mesh.vertices);
  vertex_z_rank_.resize(vertex_z_order_.size());
  z_vertices_.resize(3, mesh.vertexCount());
  for (std::size_t k = 0; k < vertex_z_order_.size(); ++k) {
    vertex_z_rank_[vertex_z_order_[k]] = static_cast<std::uint32_t>(k);
    z_vertices_.col(static_cast<Eigen::Index>(k)) = mesh.vertices.col(vertex_z_order_[k]);
  }
  cloud_.vertices = &z_vertices_;
  tree_ = std::make_unique<Tree>(3, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  tree_->buildIndex();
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
  const std::vector<std::uint32_t> record_of_face = buildFaceRecords();
  // The faces around each vertex, as their records, by a counting sort of the corners.
  const auto vertices = static_cast<std::size_t>(mesh.vertexCount());
  ring_start_.assign(vertices + 1, 0);
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    for (int k = 0; k < 3; ++k) ++ring_start_[static_cast<std::size_t>(mesh.faces(k, f)) + 1];
  }
  for (std::size_t v = 1; v <= vertices; ++v) ring_start_[v] += ring_start_[v - 1];
  ring_records_.resize(ring_start_.back());
  std::vector<std::uint32_t> next(ring_start_.begin(), ring_start_.end() - 1);
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    for (int k = 0; k < 3; ++k) {
      ring_records_[next[static_cast<std::size_t>(mesh.faces(k, f))]++] = record_of_face[static_cast<std::size_t>(f)];
    }
  }
}

std::vector<std::uint32_t> NearestSurface::buildFaceRecords() {
  const Eigen::Index faces = mesh_.faceCount();
  Eigen::Matrix3Xd centres(3, faces);
  for (Eigen::Index f = 0; f < faces; ++f) {
    centres.col(f) = (mesh_.vertices.col(mesh_.faces(0, f)) + mesh_.vertices.col(mesh_.faces(1, f)) +
                      mesh_.vertices.col(mesh_.faces(2, f))) /
                     3.0;
  }
  // The records in Z-order of their centres, each written once in that order: the faces
  // that one search measures, which lie together in space, then lie together in memory,
  // and so do their corners in z_vertices_. With the queries in Z-order too, this cuts
  // the cache misses of the exact searches (docs/registration.md).
  const std::vector<std::uint32_t> order = zOrder(centres);
  face_records_.resize(static_cast<std::size_t>(faces));
  face_centres_.resize(3, faces);
  std::vector<std::uint32_t> record_of_face(static_cast<std::size_t>(faces));
  for (std::size_t k = 0; k < order.size(); ++k) {
    const auto f = static_cast<Eigen::Index>(order[k]);
    FaceRecord& r = face_records_[k];
    const Eigen::Vector3d centre = centres.col(f);
    double radius = 0.0;
    for (int corner = 0; corner < 3; ++corner) {
      const auto vertex = static_cast<std::size_t>(mesh_.faces(corner, f));
      r.corners[static_cast<std::size_t>(corner)] = vertex_z_rank_[vertex];
      radius = std::max(radius, (mesh_.vertices.col(static_cast<Eigen::Index>(vertex)) - centre).norm());
    }
    r.normal = faceNormal(f);
    r.radius = radius;
    r.face = order[k];
    largest_face_radius_ = std::max(largest_face_radius_, r.radius);
    face_centres_.col(static_cast<Eigen::Index>(k)) = centre;
    record_of_face[order[k]] = static_cast<std::uint32_t>(k);
  }
  face_cloud_.vertices = &face_centres_;
  face_tree_ = std::make_unique<Tree>(3, face_cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(32));
  face_tree_->buildIndex();
  return record_of_face;
}

std::vector<Eigen::Index> NearestSurface::inZOrder(std::vector<Eigen::Index> vertices) const {
  std::sort(vertices.begin(), vertices.end(), [&](Eigen::Index i, Eigen::Index j) {
    return vertex_z_rank_[static_cast<std::size_t>(i)] < vertex_z_rank_[static_cast<std::size_t>(j)];
  });
  return vertices;
}

std::uint32_t NearestSurface::nearestVertex(const Eigen::Vector3d& p, double& distance2) const {
  std::uint32_t nearest = 0;
  nanoflann::KNNResultSet<double, std::uint32_t> result(1);
  result.init(&nearest, &distance2);
  tree_->findNeighbors(result, p.data(), nanoflann::SearchParams());
  return vertex_z_order_[nearest];
}

Eigen::Vector3d NearestSurface::closest(const Eigen::Vector3d& p, Eigen::Index* face) const {
  double distance2 = 0.0;
  const std::uint32_t nearest = nearestVertex(p, distance2);
  std::uint32_t record = kNoRecord;
  const Eigen::Vector3d best = closestAround(p, nearest, distance2, record);
  if (face != nullptr) *face = record == kNoRecord ? -1 : static_cast<Eigen::Index>(face_records_[record].face);
  return best;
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
  /// @p best2 is the squared distance of a surface point already found, which bounds
  /// the search from its start.
  ClosestFaceSearch(double largest_face_radius, double best2, TryFace try_face)
      : largest_face_radius_(largest_face_radius), try_face_(try_face), best2_(best2) {
    const double reach = std::sqrt(best2_) + largest_face_radius_;
    worst_ = reach * reach;
  }
  std::size_t size() const { return 1; }
  bool full() const { return true; }
  bool addPoint(double to_centre2, std::uint32_t face) {
    if (try_face_(face, to_centre2, best2_)) {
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
  double best2_;
  double worst_;
};

}  // namespace

Eigen::Vector3d NearestSurface::exactClosest(const Eigen::Vector3d& p, std::uint32_t* hint) const {
  if (mesh_.faceCount() == 0) {
    double distance2 = 0.0;
    return mesh_.vertices.col(nearestVertex(p, distance2));
  }
  double best2 = 0.0;
  Eigen::Vector3d best;
  std::uint32_t best_record = kNoRecord;
  if (hint != nullptr && *hint < face_records_.size()) {
    // The face that answered the last query, made near this one: a close first bound.
    const FaceRecord& face = face_records_[*hint];
    best = closestPointOnTriangle(p, corner(face, 0), corner(face, 1), corner(face, 2));
    best2 = (best - p).squaredNorm();
    best_record = *hint;
  } else {
    // The closest point on the faces around the nearest vertex, which is nearly always
    // the answer: the walk then measures only the few faces that could beat it.
    const std::uint32_t nearest = nearestVertex(p, best2);
    best = closestAround(p, nearest, best2, best_record);
  }
  const auto try_face = [&](std::uint32_t record, double to_centre2, double& search_best2) {
    const bool closer = tryFace(p, record, to_centre2, best, search_best2);
    if (closer) best_record = record;
    return closer;
  };
  ClosestFaceSearch<decltype(try_face)> search(largest_face_radius_, best2, try_face);
  face_tree_->findNeighbors(search, p.data(), nanoflann::SearchParams());
  if (hint != nullptr) *hint = best_record;
  return best;
}

Eigen::Vector3d NearestSurface::closestAround(const Eigen::Vector3d& p, std::uint32_t vertex, double& best2,
                                              std::uint32_t& best_record) const {
  Eigen::Vector3d best = mesh_.vertices.col(vertex);
  for (std::uint32_t i = ring_start_[vertex]; i < ring_start_[vertex + 1]; ++i) {
    const std::uint32_t record = ring_records_[i];
    if (tryFace(p, record, (face_centres_.col(record) - p).squaredNorm(), best, best2)) best_record = record;
  }
  return best;
}

bool NearestSurface::tryFace(const Eigen::Vector3d& p, std::uint32_t record, double to_centre2,
                             Eigen::Vector3d& best, double& best2) const {
  const FaceRecord& face = face_records_[record];
  // The face lies in its plane within the disc of radius r about its centre c. With h
  // the height of p over that plane and rho its offset along it, every point of the disc
  // is at least sqrt(h^2 + max(0, rho - r)^2) from p: beyond the best distance, the face
  // is skipped unmeasured. Over a smooth surface this leaves the face under p and the few
  // whose discs reach over the foot point, where a ball about c would leave every face
  // within the best distance plus r.
  const double height = face.normal.dot(p - face_centres_.col(record));
  const double height2 = height * height;
  const double along = std::sqrt(std::max(0.0, to_centre2 - height2)) - face.radius;
  if (height2 + (along > 0.0 ? along * along : 0.0) >= best2) return false;
  const Eigen::Vector3d q = closestPointOnTriangle(p, corner(face, 0), corner(face, 1), corner(face, 2));
  const double q2 = (q - p).squaredNorm();
  if (!(q2 < best2)) return false;
  best2 = q2;
  best = q;
  return true;
}

std::vector<Eigen::Index> strideSample(Eigen::Index vertices, std::size_t count) {
  std::vector<Eigen::Index> picked;
  const auto stride = std::max<Eigen::Index>(1, vertices / static_cast<Eigen::Index>(std::max<std::size_t>(count, 1)));
  for (Eigen::Index v = 0; v < vertices; v += stride) picked.push_back(v);
  return picked;
}

}  // namespace osteoscale::registration_detail
