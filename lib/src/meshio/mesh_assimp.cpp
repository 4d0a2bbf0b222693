// Meshes through assimp: every format but .vtp. This is the only file that includes
// assimp.

#include "osteoscale/atomic_file.h"
#include "osteoscale/mesh_io.h"

#include "mesh_formats.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fmt/format.h>

#include <array>
#include <map>
#include <memory>

namespace osteoscale::meshio_detail {

TriangleMesh readWithAssimp(const std::filesystem::path& path, LengthUnit unit) {
  Assimp::Importer importer;
  // Points and lines are not surfaces; drop them rather than fail on them.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(
      path.string(), aiProcess_Triangulate | aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (scene == nullptr) {
    throw MeshError(fmt::format("cannot read mesh '{}': {}", path.string(), importer.GetErrorString()));
  }
  TriangleMesh mesh;
  mesh.origin = path.string();
  mesh.file_unit = unit;
  const double to_mm = millimetresPer(unit);
  // STL repeats each vertex per face; merge exact duplicates so that edges are shared.
  std::map<std::array<float, 3>, int> index_of;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* part = scene->mMeshes[m];
    std::vector<int> local(part->mNumVertices);
    for (unsigned v = 0; v < part->mNumVertices; ++v) {
      const aiVector3D& p = part->mVertices[v];
      const auto [it, inserted] = index_of.try_emplace({p.x, p.y, p.z}, static_cast<int>(vertices.size()));
      if (inserted) vertices.emplace_back(to_mm * p.x, to_mm * p.y, to_mm * p.z);
      local[v] = it->second;
    }
    for (unsigned f = 0; f < part->mNumFaces; ++f) {
      const aiFace& face = part->mFaces[f];
      if (face.mNumIndices != 3) continue;
      faces.emplace_back(local[face.mIndices[0]], local[face.mIndices[1]], local[face.mIndices[2]]);
    }
  }
  if (faces.empty()) {
    throw MeshError(fmt::format("mesh '{}' holds no triangles ({} meshes, {} vertices)", path.string(),
                                scene->mNumMeshes, vertices.size()));
  }
  mesh.vertices.resize(3, static_cast<Eigen::Index>(vertices.size()));
  for (std::size_t i = 0; i < vertices.size(); ++i) mesh.vertices.col(static_cast<Eigen::Index>(i)) = vertices[i];
  mesh.faces.resize(3, static_cast<Eigen::Index>(faces.size()));
  for (std::size_t i = 0; i < faces.size(); ++i) mesh.faces.col(static_cast<Eigen::Index>(i)) = faces[i];
  return mesh;
}

void writeWithAssimp(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit,
                     const char* format_id) {
  // A minimal scene: one mesh, one default material, one root node. The scene's
  // destructor frees what is attached to it.
  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode();
  scene->mMaterials = new aiMaterial*[1]{new aiMaterial()};
  scene->mNumMaterials = 1;
  scene->mMeshes = new aiMesh*[1]{new aiMesh()};
  scene->mNumMeshes = 1;
  scene->mRootNode->mMeshes = new unsigned[1]{0};
  scene->mRootNode->mNumMeshes = 1;
  aiMesh* out = scene->mMeshes[0];
  out->mMaterialIndex = 0;
  out->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  out->mNumVertices = static_cast<unsigned>(mesh.vertexCount());
  out->mVertices = new aiVector3D[out->mNumVertices];
  const double from_mm = 1.0 / millimetresPer(unit);
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
    out->mVertices[v] = aiVector3D(static_cast<ai_real>(mesh.vertices(0, v) * from_mm),
                                   static_cast<ai_real>(mesh.vertices(1, v) * from_mm),
                                   static_cast<ai_real>(mesh.vertices(2, v) * from_mm));
  }
  out->mNumFaces = static_cast<unsigned>(mesh.faceCount());
  out->mFaces = new aiFace[out->mNumFaces];
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    aiFace& face = out->mFaces[f];
    face.mNumIndices = 3;
    face.mIndices = new unsigned[3]{static_cast<unsigned>(mesh.faces(0, f)), static_cast<unsigned>(mesh.faces(1, f)),
                                    static_cast<unsigned>(mesh.faces(2, f))};
  }
  Assimp::Exporter exporter;
  const aiExportDataBlob* blob = exporter.ExportToBlob(scene.get(), format_id);
  if (blob == nullptr) {
    throw MeshError(fmt::format("cannot write mesh '{}': {}", path.string(), exporter.GetErrorString()));
  }
  writeFileAtomically(path, std::string_view(static_cast<const char*>(blob->data), blob->size));
}

}  // namespace osteoscale::meshio_detail
