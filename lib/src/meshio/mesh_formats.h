#pragma once
// The two back ends of mesh I/O (private to the meshio module): assimp for the common
// formats, VTK for OpenSim's .vtp and for binary STL.

#include "osteoscale/mesh.h"

#include <filesystem>
#include <optional>

namespace osteoscale::meshio_detail {

TriangleMesh readWithAssimp(const std::filesystem::path& path, LengthUnit unit);
void writeWithAssimp(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit,
                     const char* format_id);

/// The unit is the one the file states (osteoscale writes it), else @p declared_unit,
/// else metres, as OpenSim's geometry is.
TriangleMesh readVtp(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit);
/// A binary STL through VTK's vtkSTLReader, which welds repeated vertices as it reads
/// (twice as fast as assimp and then a weld, in half the memory; bench/). It drops
/// facets whose corners weld into fewer than three points.
TriangleMesh readStl(const std::filesystem::path& path, LengthUnit unit);

void writeVtp(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit);

}  // namespace osteoscale::meshio_detail
