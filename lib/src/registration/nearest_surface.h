#pragma once
// Closest surface points for the refinement's inner loop (private to registration):
// nanoflann's KD-tree finds the nearest vertex, and the closest point on the triangles
// around it is the answer. Near a smooth bone surface sampled finer than its curvature
// this is the true closest point; it is what every ICP iteration asks, many thousand
// times, so it must be cheaper than an exact cell search.

#include "osteoscale/mesh.h"

#include <nanoflann.hpp>

#include <cstdint>
#include <memory>
#include <vector>

namespace osteoscale::registration_detail {

class NearestSurface {
 public:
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
  /// mesh without faces). Each face lies in a ball about the centre of its corners; a face
  /// can hold a point closer than the best so far, at d, only if its ball reaches within d
  /// of p, so its centre lies within d + the largest ball radius. One walk of a KD-tree of
  /// the face centres, nearest leaves first, measures the faces within that shrinking
  /// bound, each once. Cheap where faces are small, as on segmented bones.
  Eigen::Vector3d exactClosest(const Eigen::Vector3d& p) const;
  const TriangleMesh& mesh() const { return mesh_; }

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
  Eigen::Vector3d closestAround(const Eigen::Vector3d& p, std::uint32_t vertex, Eigen::Vector3d best,
                                double& best2, Eigen::Index* best_face = nullptr) const;
  /// Whether @p face holds a point closer to @p p than @p best (at squared distance
  /// @p best2), which it then takes; @p to_centre is |p - the face's centre|, and a face
  /// whose ball lies beyond the best distance is skipped unmeasured.
  bool tryFace(const Eigen::Vector3d& p, Eigen::Index face, double to_centre, Eigen::Vector3d& best,
               double& best2) const;

  const TriangleMesh& mesh_;
  Cloud cloud_;
  std::unique_ptr<Tree> tree_;
  std::vector<std::uint32_t> ring_start_;  ///< the faces around vertex v: ring_faces_[ring_start_[v] ..]
  std::vector<std::uint32_t> ring_faces_;
  /// Per face: the centre of its corners and the radius of the ball about it that holds
  /// the face, so that a face whose ball is farther than the best point so far is
  /// skipped without computing its closest point.
  Eigen::Matrix3Xd vertex_normals_;
  Eigen::Matrix3Xd face_centres_;
  Eigen::VectorXd face_radii_;
  double largest_face_radius_ = 0.0;
  Cloud face_cloud_;
  std::unique_ptr<Tree> face_tree_;
};

}  // namespace osteoscale::registration_detail
