#pragma once
// TriangleMesh as VTK PolyData, shared by the two modules that hand meshes to VTK: this
// one (the .vtp writer) and render. Kept out of the public headers so that VTK stays a
// private dependency of both.

#include "osteoscale/mesh.h"

#include <vtkPolyData.h>
#include <vtkSmartPointer.h>

namespace osteoscale::meshio_detail {

/// @p mesh as points and triangles; every coordinate multiplied by @p scale (1 / mm per
/// unit, to write in a unit).
vtkSmartPointer<vtkPolyData> toVtkPolyData(const TriangleMesh& mesh, double scale = 1.0);

}  // namespace osteoscale::meshio_detail
