// Nearest surface points through VTK's vtkStaticCellLocator, a well-kept spatial index
// over the triangles, instead of a search over every face (docs/performance.md measures
// both on a 4-million-triangle mesh).

#include "osteoscale/core/error.h"
#include "osteoscale/meshio/mesh.h"

#include "mesh_vtk.h"

#include <fmt/format.h>
#include <vtkGenericCell.h>
#include <vtkNew.h>
#include <vtkStaticCellLocator.h>

#include <cmath>

namespace osteoscale {

struct SurfaceIndex::Locator {
  vtkSmartPointer<vtkPolyData> surface;
  vtkNew<vtkStaticCellLocator> locator;
  vtkNew<vtkGenericCell> cell;  // scratch for the queries
};

SurfaceIndex::SurfaceIndex(const TriangleMesh& mesh) : locator_(std::make_unique<Locator>()) {
  if (mesh.faceCount() == 0) {
    throw InvalidArgumentError(fmt::format("mesh '{}' has no faces to measure a distance to", mesh.origin));
  }
  locator_->surface = meshio_detail::toVtkPolyData(mesh);
  locator_->locator->SetDataSet(locator_->surface);
  locator_->locator->BuildLocator();
}

SurfaceIndex::~SurfaceIndex() = default;

SurfacePoint SurfaceIndex::closest(const Eigen::Vector3d& point) const {
  double closest[3];
  vtkIdType cell_id = -1;
  int sub_id = 0;
  double distance2 = 0.0;
  const double query[3] = {point(0), point(1), point(2)};
  locator_->locator->FindClosestPoint(query, closest, locator_->cell, cell_id, sub_id, distance2);
  SurfacePoint result;
  result.position = Eigen::Vector3d(closest[0], closest[1], closest[2]);
  result.distance = std::sqrt(distance2);
  result.face = cell_id;
  return result;
}

}  // namespace osteoscale
