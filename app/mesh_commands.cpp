#include "commands.h"
#include "fit_options.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/report/report.h"
#include "osteoscale/report/mesh_report.h"

#include <fmt/format.h>

#include <iostream>
#include <memory>
#include <optional>

namespace osteoscale::cli {

namespace {

struct MeshInfoCommand {
  std::string mesh;
  std::string units;
  std::string json;

  void run() const {
    checkOutputsAreNotInputs({json}, {mesh});
    MeshDiagnostics d;
    const TriangleMesh m = readMesh(mesh, optionalUnit(units), &d);
    if (!json.empty()) writeFileAtomically(json, meshDiagnosticsJson(m, d));
    std::cout << fmt::format("mesh      {} (read as {})\n", mesh, unitName(m.file_unit));
    std::cout << fmt::format("vertices  {}\nfaces     {}\n", d.vertices, d.faces);
    std::cout << fmt::format("bounds    ({:.3f}, {:.3f}, {:.3f}) to ({:.3f}, {:.3f}, {:.3f}) mm\n", d.bounds_min.x(),
                             d.bounds_min.y(), d.bounds_min.z(), d.bounds_max.x(), d.bounds_max.y(), d.bounds_max.z());
    const Eigen::Vector3d size = d.bounds_max - d.bounds_min;
    std::cout << fmt::format("size      {:.3f} x {:.3f} x {:.3f} mm\n", size.x(), size.y(), size.z());
    if (d.clean()) {
      std::cout << fmt::format("volume    {:.6g} mm^3 (signed; > 0 means outward normals)\n", d.signed_volume);
    } else {
      std::cout << "volume    not defined: the surface is not closed and clean\n";
    }
    std::cout << fmt::format("surface   {}: {} boundary edges, {} non-manifold edges, {} duplicate faces, {} "
                             "zero-area faces\n",
                             d.clean() ? "closed" : (d.closed() ? "closed, with defects" : "OPEN"), d.boundary_edges,
                             d.non_manifold_edges, d.duplicate_faces, d.degenerate_faces);
    if (!json.empty()) std::cout << fmt::format("wrote {}\n", json);
    printWarnings(m.warnings);
  }
};

struct MeshTransformCommand {
  std::string mesh;
  std::string fit;
  std::string output;
  std::string units;
  std::string output_units;

  void run() const {
    checkOutputsAreNotInputs({output}, {mesh, fit});
    const PointModel model = readPointModel(fit);
    const TriangleMesh input = readMesh(mesh, optionalUnit(units));
    printWarnings(input.warnings);
    const TriangleMesh mapped =
        mapMesh(input, [&](const Eigen::Matrix3Xd& v) { return model.apply(v); }, model.mirrored());
    const LengthUnit unit = output_units.empty() ? input.file_unit : parseLengthUnit(output_units);
    writeMesh(output, mapped, unit);
    std::cout << fmt::format("wrote {} ({} vertices, {} faces, in {}; {} model, det of its linear part {:+.4g}{})\n",
                             output, mapped.vertexCount(), mapped.faceCount(), unitName(unit), modelKindName(model.kind),
                             model.determinant(), model.mirrored() ? ", winding reversed to keep normals outward" : "");
  }
};

}  // namespace

Action addMeshCommands(CLI::App& app) {
  CLI::App* mesh = app.add_subcommand("mesh", "Inspect meshes and apply fits to them");
  mesh->require_subcommand(1);

  auto info = std::make_shared<MeshInfoCommand>();
  CLI::App* info_cmd = mesh->add_subcommand("info", "Vertex and face counts, bounds, volume and closedness");
  info_cmd->add_option("MESH", info->mesh, "Mesh file (.stl, .obj, .ply, .off, .gltf, .glb, .vtp)")
      ->required()
      ->check(CLI::ExistingFile);
  info_cmd->add_option("--units", info->units, "Unit of the mesh file: mm (default; .vtp: m), cm or m");
  info_cmd->add_option("--json", info->json, "Also write the counts, bounds and defects as JSON");

  auto transform = std::make_shared<MeshTransformCommand>();
  CLI::App* transform_cmd = mesh->add_subcommand("transform", "Map a mesh with a fit written by `osteoscale fit --json`");
  transform_cmd->add_option("MESH", transform->mesh, "Mesh file in the fit's source frame")
      ->required()
      ->check(CLI::ExistingFile);
  transform_cmd->add_option("--fit", transform->fit, "Fit JSON")->required()->check(CLI::ExistingFile);
  transform_cmd->add_option("-o,--output", transform->output, "Output mesh (.stl, .ply, .obj or .vtp)")->required();
  transform_cmd->add_option("--units", transform->units, "Unit of the input mesh file: mm (default; .vtp: m), cm or m");
  transform_cmd->add_option("--output-units", transform->output_units, "Unit to write (default: the input's)");

  return [info_cmd, info, transform_cmd, transform]() {
    if (info_cmd->parsed()) info->run();
    if (transform_cmd->parsed()) transform->run();
  };
}

}  // namespace osteoscale::cli
