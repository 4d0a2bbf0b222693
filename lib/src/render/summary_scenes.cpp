#include "osteoscale/summary_scenes.h"

#include <fmt/format.h>

namespace osteoscale {

namespace {
constexpr Rgb kBone{0.89, 0.85, 0.79};
constexpr Rgb kLandmark{0.85, 0.1, 0.1};

double markerRadius(const TriangleMesh& mesh) {
  const Eigen::Vector3d extent = mesh.vertices.rowwise().maxCoeff() - mesh.vertices.rowwise().minCoeff();
  return std::max(0.5, 0.012 * extent.maxCoeff());
}
}  // namespace

std::vector<ViewSpec> anatomicalViews(const AnatomicalFrame& frame) {
  return {{"anterior view", frame.anterior, frame.superior},
          {"lateral view", frame.lateral, frame.superior},
          {"posterior view", -frame.anterior, frame.superior}};
}

Scene landmarkScene(const TriangleMesh& mesh, const LandmarkSet& landmarks, const AnatomicalFrame& frame,
                    const std::string& title, double superior_low, double superior_high) {
  Scene scene;
  scene.title = title;
  scene.meshes.push_back({mesh, kBone, 1.0});
  MarkerLayer markers;
  markers.color = kLandmark;
  markers.radius = markerRadius(mesh);
  markers.points.resize(3, static_cast<Eigen::Index>(landmarks.landmarks.size()));
  for (std::size_t i = 0; i < landmarks.landmarks.size(); ++i) {
    markers.names.push_back(landmarks.landmarks[i].name);
    markers.points.col(static_cast<Eigen::Index>(i)) = landmarks.landmarks[i].position;
  }
  scene.markers.push_back(markers);
  scene.views = anatomicalViews(frame);
  if (superior_low > 0.0 || superior_high < 1.0) {
    const Eigen::RowVectorXd height = frame.superior.transpose() * mesh.vertices;
    const double low = height.minCoeff();
    const double span = height.maxCoeff() - low;
    std::vector<Eigen::Index> kept;
    for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
      const double f = (height(v) - low) / span;
      if (f >= superior_low && f <= superior_high) kept.push_back(v);
    }
    scene.focus.resize(3, static_cast<Eigen::Index>(kept.size()));
    for (std::size_t i = 0; i < kept.size(); ++i) scene.focus.col(static_cast<Eigen::Index>(i)) = mesh.vertices.col(kept[i]);
    markers.radius *= 0.5;
    scene.markers.back().radius = markers.radius;
  }
  const Eigen::Vector3d extent = mesh.vertices.rowwise().maxCoeff() - mesh.vertices.rowwise().minCoeff();
  scene.legend.push_back(fmt::format("{}: {} vertices, {} faces, extent {:.1f} x {:.1f} x {:.1f} mm", mesh.origin,
                                     mesh.vertexCount(), mesh.faceCount(), extent.x(), extent.y(), extent.z()));
  scene.legend.push_back(fmt::format("{} landmarks (red spheres) from {}", landmarks.landmarks.size(), landmarks.origin));
  return scene;
}

}  // namespace osteoscale
