#pragma once
/// @file mesh_report.h
/// A mesh check (mesh.h, diagnoseMesh()) in its outputs: the JSON of `mesh info --json`.

#include "osteoscale/meshio/mesh.h"

#include <string>

namespace osteoscale {

/// `mesh info --json`: vertices, faces, bounds_mm {min, max}, extent_mm [x, y, z],
/// closed, clean, boundary_edges, non_manifold_edges, duplicate_faces,
/// degenerate_faces, volume_mm3 (null unless clean), file_unit and warnings.
std::string meshDiagnosticsJson(const TriangleMesh& mesh, const MeshDiagnostics& d);

}  // namespace osteoscale
