// Meshes through assimp: every format but .vtp. This is the only file that includes
// assimp.

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/meshio/mesh_io.h"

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

namespace {

/// An assimp scene of @p meshes scaled by @p scale: each mesh its own node and material
/// under the root, with area-weighted vertex normals when @p normals. The scene's
/// destructor frees what is attached to it.
std::unique_ptr<aiScene> sceneOf(const std::vector<SceneMesh>& meshes, double scale, bool normals) {
  auto scene = std::make_unique<aiScene>();
  const auto count = static_cast<unsigned>(meshes.size());
  scene->mRootNode = new aiNode();
  scene->mMaterials = new aiMaterial*[count];
  scene->mMeshes = new aiMesh*[count];
  scene->mNumMaterials = scene->mNumMeshes = count;
  scene->mRootNode->mChildren = new aiNode*[count];
  scene->mRootNode->mNumChildren = count;
  for (unsigned m = 0; m < count; ++m) {
    const TriangleMesh& mesh = *meshes[m].mesh;
    scene->mMaterials[m] = new aiMaterial();
    const aiString name(meshes[m].name);
    scene->mMaterials[m]->AddProperty(&name, AI_MATKEY_NAME);
    aiNode* node = new aiNode(meshes[m].name);
    node->mParent = scene->mRootNode;
    node->mMeshes = new unsigned[1]{m};
    node->mNumMeshes = 1;
    scene->mRootNode->mChildren[m] = node;
    aiMesh* out = scene->mMeshes[m] = new aiMesh();
    out->mName = name;
    out->mMaterialIndex = m;
    out->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
    out->mNumVertices = static_cast<unsigned>(mesh.vertexCount());
    out->mVertices = new aiVector3D[out->mNumVertices];
    for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
      out->mVertices[v] = aiVector3D(static_cast<ai_real>(mesh.vertices(0, v) * scale),
                                     static_cast<ai_real>(mesh.vertices(1, v) * scale),
                                     static_cast<ai_real>(mesh.vertices(2, v) * scale));
    }
    out->mNumFaces = static_cast<unsigned>(mesh.faceCount());
    out->mFaces = new aiFace[out->mNumFaces];
    Eigen::Matrix3Xd vertex_normals = Eigen::Matrix3Xd::Zero(3, mesh.vertexCount());
    for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
      aiFace& face = out->mFaces[f];
      face.mNumIndices = 3;
      face.mIndices = new unsigned[3]{static_cast<unsigned>(mesh.faces(0, f)), static_cast<unsigned>(mesh.faces(1, f)),
                                      static_cast<unsigned>(mesh.faces(2, f))};
      const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f));
      const Eigen::Vector3d area_normal =
          (mesh.vertices.col(mesh.faces(1, f)) - a).cross(mesh.vertices.col(mesh.faces(2, f)) - a);
      for (int k = 0; k < 3; ++k) vertex_normals.col(mesh.faces(k, f)) += area_normal;
    }
    if (normals) {
      out->mNormals = new aiVector3D[out->mNumVertices];
      for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
        const double length = vertex_normals.col(v).norm();
        const Eigen::Vector3d n = length > 0.0 ? Eigen::Vector3d(vertex_normals.col(v) / length) : Eigen::Vector3d::UnitZ();
        out->mNormals[v] = aiVector3D(static_cast<ai_real>(n.x()), static_cast<ai_real>(n.y()), static_cast<ai_real>(n.z()));
      }
    }
  }
  return scene;
}

std::string exportBlob(const aiScene& scene, const char* format_id, const std::string& what) {
  Assimp::Exporter exporter;
  const aiExportDataBlob* blob = exporter.ExportToBlob(&scene, format_id);
  if (blob == nullptr) throw MeshError(fmt::format("cannot write {}: {}", what, exporter.GetErrorString()));
  return std::string(static_cast<const char*>(blob->data), blob->size);
}

}  // namespace

void writeWithAssimp(const std::filesystem::path& path, const TriangleMesh& mesh, LengthUnit unit,
                     const char* format_id) {
  const std::unique_ptr<aiScene> scene = sceneOf({{"mesh", &mesh}}, 1.0 / millimetresPer(unit), false);
  writeFileAtomically(path, exportBlob(*scene, format_id, fmt::format("mesh '{}'", path.string())));
}

}  // namespace osteoscale::meshio_detail

namespace osteoscale {

std::string encodeGlb(const std::vector<SceneMesh>& meshes) {
  // glTF 2.0 lengths are metres.
  return meshio_detail::exportBlob(*meshio_detail::sceneOf(meshes, 1e-3, true), "glb2", "the glTF scene");
}

}  // namespace osteoscale
