#include "osteoscale/report/viewer_scene.h"

#include "osteoscale/core/error.h"
#include "osteoscale/meshio/mesh_io.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>

namespace osteoscale::detail {

namespace {

nlohmann::json point(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

nlohmann::json finiteOrNull(double value) { return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr); }

}  // namespace

BoneViewer boneViewer(const BoneImageData& bone, const ScaledAtlas& atlas) {
  if (bone.subject_mesh == nullptr) {
    throw InvalidArgumentError(fmt::format("bone '{}' has no subject mesh to show in a 3D view", bone.body));
  }
  const PointModel model = bone.model ? *bone.model : PointModel::fromSimilarity(*bone.fit);
  const TriangleMesh& subject = *bone.subject_mesh;
  std::vector<SceneMesh> meshes{{"subject", &subject}};
  TriangleMesh mapped;
  if (bone.specimen_mesh != nullptr) {
    mapped = mapMesh(*bone.specimen_mesh, [&](const Eigen::Matrix3Xd& v) { return model.apply(v); }, model.mirrored());
    meshes.push_back({"mapped_specimen", &mapped});
  }
  BoneViewer viewer;
  viewer.title = bone.title.empty() ? bone.body : bone.title;
  viewer.glb = encodeGlb(meshes);
  nlohmann::json landmarks = nlohmann::json::array();
  if (bone.subject_landmarks != nullptr && bone.specimen_landmarks != nullptr) {
    for (const Landmark& picked : bone.subject_landmarks->landmarks) {
      const Landmark* specimen = bone.specimen_landmarks->find(picked.name);
      if (specimen == nullptr || picked.weight <= 0.0 || specimen->weight <= 0.0) continue;
      const Eigen::Vector3d to = model.apply(specimen->position);
      landmarks.push_back({{"name", picked.name},
                           {"subject", point(picked.position)},
                           {"mapped", point(to)},
                           {"residual_mm", (to - picked.position).norm()}});
    }
  }
  nlohmann::json attachments = nlohmann::json::array();
  for (const ScaledMuscle& muscle : atlas.muscles) {
    for (const ScaledPoint& p : muscle.points) {
      if (!p.mapped || p.specimen_body != bone.body) continue;
      attachments.push_back({{"muscle", muscle.subject_name},
                             {"role", p.role},
                             {"position", point(p.subject)},
                             {"predicted_error_mm", finiteOrNull(p.predicted_error)}});
    }
  }
  const Eigen::Vector3d extent = subject.extent();
  const ViewSpec first = bone.views.empty() ? ViewSpec{} : bone.views.front();
  const nlohmann::json scene = {{"landmarks", landmarks},
                                {"attachments", attachments},
                                {"toward_camera", point(first.toward_camera)},
                                {"up", point(first.up)},
                                {"marker_radius_mm", std::max(0.5, 0.01 * extent.maxCoeff())}};
  viewer.scene_json = scene.dump();
  return viewer;
}

}  // namespace osteoscale::detail
