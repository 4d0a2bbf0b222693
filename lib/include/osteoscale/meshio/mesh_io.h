#pragma once
/// @file mesh_io.h
/// Reading and writing triangle meshes. STL (ASCII and binary), OBJ, PLY, OFF and
/// glTF/GLB go through assimp; VTK XML PolyData (.vtp, OpenSim's geometry format)
/// through VTK's XML reader and writer. Quads and polygons are triangulated, vertices
/// shared between faces are merged, and coordinates are converted to millimetres.

#include "osteoscale/meshio/mesh.h"

#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace osteoscale {

/// A mesh file that cannot be read or written as a mesh.
class MeshError : public Error {
 public:
  using Error::Error;
};

/// Reads a mesh. glTF states its unit (metres, by its specification), and so do the .vtp
/// files osteoscale writes; other .vtp files are in metres by OpenSim's convention. The
/// other formats state none, so @p declared_unit applies, and mm by default.
/// Duplicate faces, non-manifold edges, zero-area faces and a size no bone has in that
/// unit are not errors: they are listed in the mesh's `warnings`.
/// @throws IoError when the file cannot be read; MeshError carrying assimp's or VTK's
///         own message when it cannot be parsed, when it holds no triangles, a face
///         naming a vertex it lacks, or a vertex that is not finite;
///         ParseError when a declared unit contradicts the file's.
/// @param diagnostics  when given, receives diagnoseMesh() of the mesh as read, which
///                     reading computes anyway (for `mesh info`, which shows it).
TriangleMesh readMesh(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit = std::nullopt,
                      MeshDiagnostics* diagnostics = nullptr);

/// readMesh() of two files at once, on two threads: a CT segmentation's STL is over 100 MB
/// (docs/performance.md). Where both fail, the first's error is the one thrown.
std::pair<TriangleMesh, TriangleMesh> readMeshPair(const std::filesystem::path& first,
                                                   std::optional<LengthUnit> first_unit,
                                                   const std::filesystem::path& second,
                                                   std::optional<LengthUnit> second_unit);

/// Writes @p mesh in the format of the extension (.stl binary, .ply binary, .obj, .vtp),
/// in @p unit, atomically. @throws MeshError, IoError
void writeMesh(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit = LengthUnit::Millimetre);

/// @p mesh with at most @p max_faces triangles, for display (the report's 3D view): VTK's
/// quadric-error decimation, which keeps the shape where it matters most to the eye. A
/// mesh already within the bound is returned as it is.
TriangleMesh decimateForDisplay(const TriangleMesh& mesh, Eigen::Index max_faces);

/// A mesh of a glTF scene and the name of its node.
struct SceneMesh {
  std::string name;
  const TriangleMesh* mesh = nullptr;
};

/// The meshes as one binary glTF 2.0 file (assimp's "glb2" exporter), in metres as glTF
/// requires (readMesh() reads it back in mm), each its own
/// node and material, with area-weighted vertex normals. @throws MeshError when assimp
/// cannot export
std::string encodeGlb(const std::vector<SceneMesh>& meshes);

/// Points with named per-point arrays, for ParaView: mapped attachments with their
/// predicted error, muscle and role.
struct PointCloud {
  std::vector<Eigen::Vector3d> points;                                      ///< mm
  std::vector<std::pair<std::string, std::vector<double>>> numbers;         ///< one value per point
  std::vector<std::pair<std::string, std::vector<std::string>>> labels;     ///< one string per point
};

/// Writes @p cloud as VTK XML PolyData (.vtp): one vertex cell per point, each array as
/// point data, the unit stated as mesh .vtp files state it, atomically.
/// @throws InvalidArgumentError for an array of another length; MeshError, IoError
void writePointCloudVtp(const std::filesystem::path& path, const PointCloud& cloud,
                        LengthUnit unit = LengthUnit::Millimetre);

}  // namespace osteoscale
