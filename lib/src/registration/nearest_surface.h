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
  /// The closest point to @p p on the faces around the vertex nearest to it.
  Eigen::Vector3d closest(const Eigen::Vector3d& p) const;
  /// The closest point to @p p on the whole surface, exactly: it lies within r of p (r
  /// the nearest vertex's distance), and a triangle holding such a point has a vertex
  /// within r + the longest edge, so the faces around the vertices in that radius are
  /// all the candidates. Cheap where edges are short, as on segmented bones.
  Eigen::Vector3d exactClosest(const Eigen::Vector3d& p) const;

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
                                double& best2) const;

  const TriangleMesh& mesh_;
  double longest_edge_ = 0.0;
  Cloud cloud_;
  std::unique_ptr<Tree> tree_;
  std::vector<std::uint32_t> ring_start_;  ///< the faces around vertex v: ring_faces_[ring_start_[v] ..]
  std::vector<std::uint32_t> ring_faces_;
};

}  // namespace osteoscale::registration_detail
