#pragma once
// TriangleMesh as VTK PolyData, for the .vtp writer. Private to meshio, so that VTK stays
// a private dependency (render builds its own, sharing the coordinates for drawing).

#include "osteoscale/meshio/mesh.h"

#include <vtkPolyData.h>
#include <filesystem>
#include <vtkSmartPointer.h>

namespace osteoscale::meshio_detail {

/// @p mesh as points and triangles; every coordinate multiplied by @p scale (1 / mm per
/// unit, to write in a unit).
vtkSmartPointer<vtkPolyData> toVtkPolyData(const TriangleMesh& mesh, double scale = 1.0);

/// Writes @p data as ASCII VTK XML PolyData, stating @p unit in its field data (which
/// readVtp() reads back), atomically. @throws MeshError, IoError
void writePolyData(const std::filesystem::path& path, vtkPolyData* data, LengthUnit unit);

}  // namespace osteoscale::meshio_detail
