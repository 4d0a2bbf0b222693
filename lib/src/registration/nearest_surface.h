#pragma once
// Closest surface points for the refinement's inner loop (private to registration):
// nanoflann's KD-tree finds the nearest vertex, and the closest point on the triangles
// around it is the answer. Near a smooth bone surface sampled finer than its curvature
// this is the true closest point; it is what every ICP iteration asks, many thousand
// times, so it must be cheaper than an exact cell search.

#include "osteoscale/meshio/mesh.h"

#include <nanoflann.hpp>

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace osteoscale::registration_detail {

class NearestSurface {
 public:
  /// No face record: the value a hint for exactClosest starts at.
  static constexpr std::uint32_t kNoRecord = std::numeric_limits<std::uint32_t>::max();
  /// @p mesh must outlive this.
  explicit NearestSurface(const TriangleMesh& mesh);
  /// The closest point to @p p on the faces around the vertex nearest to it, and in
  /// @p face (when given) the face it lies on (-1 for a vertex without faces).
  Eigen::Vector3d closest(const Eigen::Vector3d& p, Eigen::Index* face = nullptr) const;
  /// The unit normal of @p face (zero for a degenerate face).
  Eigen::Vector3d faceNormal(Eigen::Index face) const;
  /// The area-weighted mean of the normals of the faces around @p vertex, unit length.
  Eigen::Vector3d vertexNormal(Eigen::Index vertex) const { return vertex_normals_.col(vertex); }
  /// The closest point to @p p on the whole surface, exactly (the nearest vertex for a
  /// mesh without faces). A face can hold a point closer than the best so far, at d, only
  /// if the disc about its centre that holds it reaches within d of p, so its centre lies
  /// within d + the largest disc radius. One walk of a KD-tree of the face centres,
  /// nearest leaves first, measures the faces within that shrinking bound whose discs
  /// pass (docs/registration.md, "What it reports").
  /// @p hint, when given, holds the face record that answered a query near this one
  /// (kNoRecord at first), and is set to this one's.
  Eigen::Vector3d exactClosest(const Eigen::Vector3d& p, std::uint32_t* hint = nullptr) const;
  const TriangleMesh& mesh() const { return mesh_; }
  /// The mesh's vertex indices in Z-order (Morton order) of their positions: queries
  /// made in this order land near the previous one, on faces still in the cache.
  const std::vector<std::uint32_t>& vertexZOrder() const { return vertex_z_order_; }
  /// @p vertices, indices of this mesh's vertices, sorted into that order.
  std::vector<Eigen::Index> inZOrder(std::vector<Eigen::Index> vertices) const;

 private:
  struct Cloud {
    const Eigen::Matrix3Xd* vertices = nullptr;
    std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(vertices->cols()); }
    double kdtree_get_pt(std::size_t i, std::size_t axis) const {
      return (*vertices)(static_cast<Eigen::Index>(axis), static_cast<Eigen::Index>(i));
    }
    template <typename Box>
    bool kdtree_get_bbox(Box&) const {
      return false;
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, 3, std::uint32_t>;

  /// The vertex nearest to @p p, and its squared distance.
  std::uint32_t nearestVertex(const Eigen::Vector3d& p, double& distance2) const;
  /// The closest point to @p p on the faces around @p vertex, which is at squared
  /// distance @p best2 from it; @p best2 becomes the answer's, and @p best_record its
  /// face's record when a face is closer than the vertex itself (else it is unchanged).
  Eigen::Vector3d closestAround(const Eigen::Vector3d& p, std::uint32_t vertex, double& best2,
                                std::uint32_t& best_record) const;
  /// One face as the closest-point searches read it, in one piece of memory: its unit
  /// normal (zero when degenerate), the radius of the disc about its centre
  /// (face_centres_), in its plane, that holds it, and its corners as columns of
  /// z_vertices_, read only for a face the disc test lets through. 48 bytes a face: a
  /// CT-resolution bone has 2 million (docs/registration.md).
  struct FaceRecord {
    Eigen::Vector3d normal;
    double radius = 0.0;
    std::array<std::uint32_t, 3> corners{};  ///< in z_vertices_
    std::uint32_t face = 0;  ///< its index in the mesh
  };
  /// Corner @p k of @p face.
  Eigen::Vector3d corner(const FaceRecord& face, int k) const {
    return z_vertices_.col(face.corners[static_cast<std::size_t>(k)]);
  }
  /// The face records in Z-order and the face-centre tree over them; returns each face's
  /// record.
  std::vector<std::uint32_t> buildFaceRecords();
  /// Whether face record @p record holds a point closer to @p p than @p best (at squared
  /// distance @p best2), which it then takes; @p to_centre2 is |p - the face's centre|^2,
  /// and a face whose disc lies beyond the best distance is skipped unmeasured.
  bool tryFace(const Eigen::Vector3d& p, std::uint32_t record, double to_centre2, Eigen::Vector3d& best,
               double& best2) const;

  const TriangleMesh& mesh_;
  Cloud cloud_;
  std::unique_ptr<Tree> tree_;
  Eigen::Matrix3Xd z_vertices_;  ///< the mesh's vertices in Z-order, for the vertex tree
  std::vector<std::uint32_t> ring_start_;  ///< the faces around vertex v: ring_records_[ring_start_[v] ..]
  std::vector<std::uint32_t> ring_records_;  ///< records, in face_records_
  Eigen::Matrix3Xd vertex_normals_;
  std::vector<FaceRecord> face_records_;  ///< in Z-order of their centres
  Eigen::Matrix3Xd face_centres_;  ///< of face_records_, in their order, for the tree
  double largest_face_radius_ = 0.0;
  std::vector<std::uint32_t> vertex_z_order_;
  std::vector<std::uint32_t> vertex_z_rank_;  ///< vertex v is vertex_z_order_[vertex_z_rank_[v]]
  Cloud face_cloud_;
  std::unique_ptr<Tree> face_tree_;
};

/// Every k-th vertex, so that about @p count are taken: deterministic, and spread over
/// the surface as the vertex order is.
std::vector<Eigen::Index> strideSample(Eigen::Index vertices, std::size_t count);

}  // namespace osteoscale::registration_detail
