#pragma once
/// @file mesh.h
/// Triangle meshes of bones and the geometry osteoscale needs on them: applying a fit,
/// signed volume, closest points, and the distances of landmarks to the surface.
/// Vertices are in millimetres.

#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/core/units.h"
#include "osteoscale/core/warning.h"

#include <Eigen/Core>

#include <memory>
#include <optional>
#include <functional>
#include <string>
#include <vector>

namespace osteoscale {

/// An indexed triangle mesh.
struct TriangleMesh {
  std::string origin;                             ///< where it came from, for messages
  LengthUnit file_unit = LengthUnit::Millimetre;  ///< the unit of the file it was read from
  Eigen::Matrix3Xd vertices;                      ///< 3 x V, mm
  Eigen::Matrix3Xi faces;                         ///< 3 x F vertex indices, counter-clockwise seen from outside
  /// What reading found suspicious but usable (duplicate faces, non-manifold edges, zero
  /// areas, an open surface, a unit that looks wrong), each a full sentence naming the fix.
  std::vector<Warning> warnings;

  Eigen::Index vertexCount() const { return vertices.cols(); }
  Eigen::Index faceCount() const { return faces.cols(); }
  /// The size of its axis-aligned bounding box along x, y and z, mm (a mesh with vertices).
  Eigen::Vector3d extent() const { return vertices.rowwise().maxCoeff() - vertices.rowwise().minCoeff(); }
};

/// What a mesh check finds.
struct MeshDiagnostics {
  Eigen::Index vertices = 0;
  Eigen::Index faces = 0;
  Eigen::Index degenerate_faces = 0;       ///< zero area (repeated or collinear vertices)
  Eigen::Index boundary_edges = 0;         ///< used by one face: the surface is open there
  Eigen::Index non_manifold_edges = 0;     ///< used by more than two faces
  Eigen::Index duplicate_faces = 0;        ///< faces on the same three vertices as an earlier face
  double signed_volume = 0.0;              ///< mm^3; > 0 for a closed mesh with outward normals
  Eigen::Vector3d bounds_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d bounds_max = Eigen::Vector3d::Zero();
  bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0; }
  /// Closed, and no duplicate or zero-area faces: what a volume needs.
  bool clean() const { return closed() && duplicate_faces == 0 && degenerate_faces == 0; }
};

/// Counts, bounds and the surface's defects in O(F): edges and faces are grouped by their
/// smallest vertex with a counting sort, and only each small group is sorted.
MeshDiagnostics diagnoseMesh(const TriangleMesh& mesh);

/// One sentence per defect that @p d found, naming its count and a repair. Real meshes
/// have them (OpenSim's Rajagopal tibia has non-manifold edges and duplicate faces) and
/// drawing, nearest points and fits do not mind, so they are warnings, not errors.
std::vector<Warning> meshDefectWarnings(const std::string& origin, const MeshDiagnostics& d);

/// The volume enclosed by a closed mesh, by the divergence theorem: sum over faces of
/// v0 . (v1 x v2) / 6. Positive when the faces wind counter-clockwise seen from outside.
/// Meaningful only for a clean mesh; see enclosedVolume().
double signedVolume(const TriangleMesh& mesh);

/// signedVolume() of a mesh that encloses one: @throws InvalidArgumentError naming the
/// defect counts and the repair when the mesh is open, non-manifold, or has duplicate
/// or zero-area faces, which make the sum count some volume twice or not at all.
double enclosedVolume(const TriangleMesh& mesh);

/// Several meshes of one body (a tibia and its fibula) as one: vertices and faces
/// concatenated, every part's warnings kept, origins joined with " + ". The unit is the
/// first part's. @throws InvalidArgumentError for no parts
TriangleMesh mergeMeshes(const std::vector<TriangleMesh>& parts);

/// Maps every vertex by @p transform. A mirror (det R = -1) would turn the surface
/// inside out, so the winding of every face is reversed to keep normals outward.
TriangleMesh transformMesh(const TriangleMesh& mesh, const SimilarityTransform& transform);

/// Maps every vertex by @p map (any model's apply: an affine map, a thin-plate spline),
/// and reverses the winding when @p mirrored, as transformMesh() does.
TriangleMesh mapMesh(const TriangleMesh& mesh, const std::function<Eigen::Matrix3Xd(const Eigen::Matrix3Xd&)>& map,
                     bool mirrored);

/// The closest point on triangle (a, b, c) to p (Ericson 2005, Real-Time Collision
/// Detection, section 5.1.5).
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c);

/// The mesh's shells: its connected pieces, faces joined through shared vertices, each with
/// its own vertices, the largest (by faces) first, named "<origin> shell k of n". A
/// segmented tibia often holds the fibula as a second shell. Vertices on no face are left out.
std::vector<TriangleMesh> meshShells(const TriangleMesh& mesh);

/// The shells that may be a bone: those of 1 % of the mesh's faces or more, the largest
/// first (a segmentation's specks are not). Their indices are meshShells()'s.
std::vector<TriangleMesh> significantShells(const TriangleMesh& mesh);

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
/// (BM_CheckLandmarksOnLargeMesh in bench/; docs/performance.md).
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
/// The same through an index already built on the mesh.
std::vector<LandmarkSurfaceDistance> landmarkSurfaceDistances(const SurfaceIndex& index, const LandmarkSet& set,
                                                              double threshold);

/// Points meant to lie on or near a bone (its landmarks, or an atlas's attachments on
/// it) that lie, at the median, farther than 50 mm from its surface are in another unit
/// or frame than the mesh: a sentence naming @p what, the distance, the unit pair their
/// extents suggest, and the fix (WarningCode::PointsOffMesh); none when they are near.
/// Points with non-finite coordinates are skipped.
std::optional<Warning> farFromMeshWarning(const TriangleMesh& mesh, const SurfaceIndex& index,
                               const std::vector<Eigen::Vector3d>& points, const std::string& what,
                               LengthUnit points_unit);

/// @p set with every landmark that has coordinates moved onto its closest surface point.
LandmarkSet snapLandmarks(const TriangleMesh& mesh, const LandmarkSet& set);

}  // namespace osteoscale
