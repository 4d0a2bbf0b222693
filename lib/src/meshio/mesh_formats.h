#pragma once
// The two back ends of mesh I/O (private to the meshio module): assimp for the common
// formats, VTK for OpenSim's .vtp and for binary STL.

#include "osteoscale/meshio/mesh.h"

#include <filesystem>
#include <optional>

namespace osteoscale::meshio_detail {

TriangleMesh readWithAssimp(const std::filesystem::path& path, LengthUnit unit);
void writeWithAssimp(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit,
                     const char* format_id);

/// The unit is the one the file states (osteoscale writes it), else @p declared_unit,
/// else metres, as OpenSim's geometry is.
TriangleMesh readVtp(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit);
/// A binary STL through VTK's vtkSTLReader, its coincident corners welded exactly, and the
/// facets whose corners weld into fewer than three points dropped (bench/, BM_ReadLargeStl).
TriangleMesh readStl(const std::filesystem::path& path, LengthUnit unit);
/// The same through vtkSTLReader's own merging, slower: the twin readStl() is tested against.
TriangleMesh readStlMergedByVtk(const std::filesystem::path& path, LengthUnit unit);

void writeVtp(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit);

}  // namespace osteoscale::meshio_detail
