#pragma once
/// @file mesh.h
/// Triangle meshes of bones and the geometry osteoscale needs on them: applying a fit,
/// signed volume, closest points, and the distances of landmarks to the surface.
/// Vertices are in millimetres.

#include "osteoscale/fit.h"
#include "osteoscale/landmarks.h"
#include "osteoscale/units.h"

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

namespace osteoscale {

/// An indexed triangle mesh.
struct TriangleMesh {
  std::string origin;                             ///< where it came from, for messages
  LengthUnit file_unit = LengthUnit::Millimetre;  ///< the unit of the file it was read from
  Eigen::Matrix3Xd vertices;                      ///< 3 x V, mm
  Eigen::Matrix3Xi faces;                         ///< 3 x F vertex indices, counter-clockwise seen from outside

  Eigen::Index vertexCount() const { return vertices.cols(); }
  Eigen::Index faceCount() const { return faces.cols(); }
};

/// What a mesh check finds.
struct MeshDiagnostics {
  Eigen::Index vertices = 0;
  Eigen::Index faces = 0;
  Eigen::Index degenerate_faces = 0;       ///< zero area (repeated or collinear vertices)
  Eigen::Index boundary_edges = 0;         ///< used by one face: the surface is open there
  Eigen::Index non_manifold_edges = 0;     ///< used by more than two faces
  double signed_volume = 0.0;              ///< mm^3; > 0 for a closed mesh with outward normals
  Eigen::Vector3d bounds_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d bounds_max = Eigen::Vector3d::Zero();
  bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0; }
};

MeshDiagnostics diagnoseMesh(const TriangleMesh& mesh);

/// The volume enclosed by a closed mesh, by the divergence theorem: sum over faces of
/// v0 . (v1 x v2) / 6. Positive when the faces wind counter-clockwise seen from outside.
double signedVolume(const TriangleMesh& mesh);

/// Maps every vertex by @p transform. A mirror (det R = -1) would turn the surface
/// inside out, so the winding of every face is reversed to keep normals outward.
TriangleMesh transformMesh(const TriangleMesh& mesh, const SimilarityTransform& transform);

/// The closest point on triangle (a, b, c) to p (Ericson 2005, Real-Time Collision
/// Detection, section 5.1.5).
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c);

/// The closest point on the mesh surface to @p point, and its distance.
struct SurfacePoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double distance = 0.0;
  Eigen::Index face = -1;
};

/// Exact closest point over all faces, by checking every face: O(F) a query, the
/// reference SurfaceIndex is tested against. @throws InvalidArgumentError for a mesh
/// without faces.
SurfacePoint closestSurfacePoint(const TriangleMesh& mesh, const Eigen::Vector3d& point);

/// Closest points on one mesh for many queries: VTK's vtkStaticCellLocator, built once in
/// O(F log F), answers each query in about O(log F), exactly as closestSurfacePoint() does
/// (1,000 landmarks on a 4-million-triangle mesh take well under 2 s; bench/).
class SurfaceIndex {
 public:
  /// @throws InvalidArgumentError for a mesh without faces. @p mesh must outlive the index.
  explicit SurfaceIndex(const TriangleMesh& mesh);
  ~SurfaceIndex();
  SurfaceIndex(const SurfaceIndex&) = delete;
  SurfaceIndex& operator=(const SurfaceIndex&) = delete;
  SurfacePoint closest(const Eigen::Vector3d& point) const;

 private:
  struct Locator;  // VTK stays out of this header
  std::unique_ptr<Locator> locator_;
};

/// Each landmark's distance to the surface.
struct LandmarkSurfaceDistance {
  std::string name;
  double weight = 1.0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d surface_point = Eigen::Vector3d::Zero();
  double distance = 0.0;  ///< mm; NaN for a missing landmark without coordinates
  bool far = false;       ///< distance > the threshold, for a landmark meant to lie on the surface
};

/// Distances of every landmark of @p set to @p mesh; `far` marks those beyond
/// @p threshold (mm).
std::vector<LandmarkSurfaceDistance> landmarkSurfaceDistances(const TriangleMesh& mesh, const LandmarkSet& set,
                                                              double threshold);

/// @p set with every landmark that has coordinates moved onto its closest surface point.
LandmarkSet snapLandmarks(const TriangleMesh& mesh, const LandmarkSet& set);

}  // namespace osteoscale
