// The machine-readable form of a mesh check, for `mesh info --json`.

#include "osteoscale/report/mesh_report.h"

#include "json_numbers.h"
#include "osteoscale/core/version.h"
#include "report/json_documents.h"

#include <nlohmann/json.hpp>

namespace osteoscale {

using report_detail::vector3;

std::string meshDiagnosticsJson(const TriangleMesh& mesh, const MeshDiagnostics& d) {
  nlohmann::json out;
  out["version"] = version();
  out["mesh"] = mesh.origin;
  out["file_unit"] = std::string(unitName(mesh.file_unit));
  out["vertices"] = d.vertices;
  out["faces"] = d.faces;
  out["bounds_mm"] = {{"min", vector3(d.bounds_min)}, {"max", vector3(d.bounds_max)}};
  out["extent_mm"] = vector3(d.bounds_max - d.bounds_min);
  out["closed"] = d.closed();
  out["clean"] = d.clean();
  out["boundary_edges"] = d.boundary_edges;
  out["non_manifold_edges"] = d.non_manifold_edges;
  out["duplicate_faces"] = d.duplicate_faces;
  out["degenerate_faces"] = d.degenerate_faces;
  // The divergence-theorem sum counts defects' volume twice or not at all.
  out["volume_mm3"] = d.clean() ? nlohmann::json(d.signed_volume) : nlohmann::json(nullptr);
  out["warnings"] = warningsToJson(mesh.warnings);
  return formatJson(out);
}

}  // namespace osteoscale
