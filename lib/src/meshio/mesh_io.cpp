#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/core/text_fields.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/both_at_once.h"
#include "osteoscale/core/error.h"

#include "mesh_formats.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <fstream>
#include <optional>

namespace osteoscale {

namespace {

std::string lowerExtension(const std::filesystem::path& path) { return text::lowercase(path.extension().string()); }

}  // namespace

namespace {

/// Refuses what no computation can use, and warns of what is suspicious but usable:
/// duplicate faces, non-manifold edges and zero-area faces are common in real meshes
/// and harmless to reading, drawing, nearest points and fits (docs/meshes.md).
TriangleMesh validated(TriangleMesh mesh, MeshDiagnostics* diagnostics) {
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
  if (diagnostics != nullptr) *diagnostics = d;
  mesh.warnings = meshDefectWarnings(mesh.origin, d);
  const double extent = (d.bounds_max - d.bounds_min).maxCoeff();
  if (extent < 5.0) {
    mesh.warnings.emplace_back(WarningCode::MeshSizeImplausible, fmt::format(
        "mesh '{}' is {:.3g} mm across, read as {}: no bone is that small; if the file is in metres (as OpenSim's "
        "are), pass --units m",
        mesh.origin, extent, unitName(mesh.file_unit)));
  } else if (extent > 2000.0) {
    mesh.warnings.emplace_back(WarningCode::MeshSizeImplausible, fmt::format(
        "mesh '{}' is {:.4g} mm across, read as {}: no bone is that large; if the file is in mm, pass --units mm",
        mesh.origin, extent, unitName(mesh.file_unit)));
  }
  return mesh;
}

/// The facet count a binary STL's header states, when the file's size agrees with it
/// (80 bytes of header, a 4-byte count, 50 bytes a facet); nothing for ASCII STL.
std::optional<std::uint32_t> binaryStlFacets(const std::filesystem::path& path, std::uintmax_t size) {
  if (size < 84) return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  unsigned char header[84];
  if (!in.read(reinterpret_cast<char*>(header), sizeof header)) return std::nullopt;
  const std::uint32_t count = static_cast<std::uint32_t>(header[80]) | (static_cast<std::uint32_t>(header[81]) << 8) |
                              (static_cast<std::uint32_t>(header[82]) << 16) |
                              (static_cast<std::uint32_t>(header[83]) << 24);
  if (size != 84 + 50 * static_cast<std::uintmax_t>(count)) return std::nullopt;
  return count;
}

}  // namespace

TriangleMesh readMesh(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit,
                      MeshDiagnostics* diagnostics) {
  const std::string extension = lowerExtension(path);
  // IoError for a missing or unreadable file, before any parser sees it; the file is not
  // read here, as a segmentation's STL is 100 MB.
  const std::uintmax_t size = checkReadable(path);
  if (extension == ".vtp") {
    return validated(meshio_detail::readVtp(path, declared_unit), diagnostics);
  }
  // glTF 2.0 specifies metres; nothing else these formats hold states a unit.
  const bool gltf = extension == ".gltf" || extension == ".glb";
  if (gltf && declared_unit && *declared_unit != LengthUnit::Metre) {
    throw ParseError(path.string(), 0,
                     fmt::format("glTF files are in metres by specification, but {} was declared",
                                 unitName(*declared_unit)));
  }
  const LengthUnit unit = gltf ? LengthUnit::Metre : declared_unit.value_or(LengthUnit::Millimetre);
  if (extension == ".stl") {
    if (const std::optional<std::uint32_t> facets = binaryStlFacets(path, size)) {
      TriangleMesh mesh = validated(meshio_detail::readStl(path, unit), diagnostics);
      if (const auto dropped = static_cast<Eigen::Index>(*facets) - mesh.faceCount(); dropped > 0) {
        mesh.warnings.emplace_back(WarningCode::MeshCoincidentCorners, fmt::format("mesh '{}': {} of its {} facets have corners that coincide and were "
                                            "dropped as zero-area",
                                            mesh.origin, dropped, *facets));
      }
      return mesh;
    }
  }
  return validated(meshio_detail::readWithAssimp(path, unit), diagnostics);
}

std::pair<TriangleMesh, TriangleMesh> readMeshPair(const std::filesystem::path& first,
                                                   std::optional<LengthUnit> first_unit,
                                                   const std::filesystem::path& second,
                                                   std::optional<LengthUnit> second_unit) {
  return bothAtOnce([&] { return readMesh(first, first_unit); }, [&] { return readMesh(second, second_unit); });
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
