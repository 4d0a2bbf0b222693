#include "osteoscale/mesh_io.h"
#include "osteoscale/text_fields.h"

#include "osteoscale/atomic_file.h"
#include "osteoscale/error.h"

#include "mesh_formats.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>

namespace osteoscale {

namespace {

std::string lowerExtension(const std::filesystem::path& path) { return text::lowercase(path.extension().string()); }

}  // namespace

namespace {

/// Refuses what no computation can use, and warns of what is suspicious but usable:
/// duplicate faces, non-manifold edges and zero-area faces are common in real meshes
/// and harmless to reading, drawing, nearest points and fits (docs/meshes.md).
TriangleMesh validated(TriangleMesh mesh) {
  // A face naming a vertex the mesh does not have, and a vertex that is not a point.
  // Checked first, as everything after indexes and measures.
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.faces(k, f);
      if (v < 0 || v >= mesh.vertexCount()) {
        throw MeshError(fmt::format("mesh '{}': face {} refers to vertex {}, but the mesh has {} vertices (0 to {})",
                                    mesh.origin, f, v, mesh.vertexCount(), mesh.vertexCount() - 1));
      }
    }
  }
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
    if (!mesh.vertices.col(v).allFinite()) {
      throw MeshError(fmt::format("mesh '{}': vertex {} is ({}, {}, {}), not a finite point; the file is corrupt or "
                                  "was exported from a failed operation",
                                  mesh.origin, v, mesh.vertices(0, v), mesh.vertices(1, v), mesh.vertices(2, v)));
    }
  }
  const MeshDiagnostics d = diagnoseMesh(mesh);
  mesh.warnings = meshDefectWarnings(mesh.origin, d);
  const double extent = (d.bounds_max - d.bounds_min).maxCoeff();
  if (extent < 5.0) {
    mesh.warnings.push_back(fmt::format(
        "mesh '{}' is {:.3g} mm across, read as {}: no bone is that small; if the file is in metres (as OpenSim's "
        "are), pass --units m",
        mesh.origin, extent, unitName(mesh.file_unit)));
  } else if (extent > 2000.0) {
    mesh.warnings.push_back(fmt::format(
        "mesh '{}' is {:.4g} mm across, read as {}: no bone is that large; if the file is in mm, pass --units mm",
        mesh.origin, extent, unitName(mesh.file_unit)));
  }
  return mesh;
}

}  // namespace

TriangleMesh readMesh(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit) {
  const std::string extension = lowerExtension(path);
  readFile(path);  // IoError for a missing or unreadable file, before any parser sees it
  if (extension == ".vtp") {
    return validated(meshio_detail::readVtp(path, declared_unit));
  }
  // glTF 2.0 specifies metres; nothing else these formats hold states a unit.
  const bool gltf = extension == ".gltf" || extension == ".glb";
  if (gltf && declared_unit && *declared_unit != LengthUnit::Metre) {
    throw ParseError(path.string(), 0,
                     fmt::format("glTF files are in metres by specification, but {} was declared",
                                 unitName(*declared_unit)));
  }
  const LengthUnit unit = gltf ? LengthUnit::Metre : declared_unit.value_or(LengthUnit::Millimetre);
  return validated(meshio_detail::readWithAssimp(path, unit));
}

void writeMesh(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit) {
  const std::string extension = lowerExtension(path);
  if (extension == ".vtp") return meshio_detail::writeVtp(path, mesh, unit);
  if (extension == ".stl") return meshio_detail::writeWithAssimp(path, mesh, unit, "stlb");
  if (extension == ".ply") return meshio_detail::writeWithAssimp(path, mesh, unit, "plyb");
  if (extension == ".obj") return meshio_detail::writeWithAssimp(path, mesh, unit, "objnomtl");
  throw MeshError(fmt::format("cannot write mesh '{}': use .stl, .ply, .obj or .vtp", path.string()));
}

}  // namespace osteoscale
