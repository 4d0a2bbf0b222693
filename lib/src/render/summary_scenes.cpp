#include "osteoscale/render/summary_scenes.h"

#include <fmt/format.h>

#include <optional>

#include <algorithm>
#include <cmath>

namespace osteoscale {

namespace {
constexpr Rgb kBone{0.89, 0.85, 0.79};
constexpr Rgb kLandmark{0.85, 0.1, 0.1};

/// A marker size that reads at the bone's scale: @p fraction of its largest extent.
double markerRadius(const TriangleMesh& mesh, double fraction = 0.01) {
  const Eigen::Vector3d extent = mesh.extent();
  return std::max(0.5, fraction * extent.maxCoeff());
}

MarkerLayer markersOf(const LandmarkSet& set, const PointModel* map, Rgb color, MarkerLayer::Shape shape,
                      double radius, bool labels) {
  MarkerLayer layer;
  layer.color = color;
  layer.shape = shape;
  layer.radius = radius;
  layer.show_labels = labels;
  layer.points.resize(3, static_cast<Eigen::Index>(set.landmarks.size()));
  for (std::size_t i = 0; i < set.landmarks.size(); ++i) {
    const Eigen::Vector3d p = set.landmarks[i].position;
    layer.points.col(static_cast<Eigen::Index>(i)) = map ? map->apply(p) : p;
    layer.names.push_back(set.landmarks[i].name);
  }
  return layer;
}

}  // namespace

std::vector<ViewSpec> anatomicalViews(const AnatomicalFrame& frame) {
  return {{"anterior view", frame.anterior, frame.superior},
          {"lateral view", frame.lateral, frame.superior},
          {"posterior view", -frame.anterior, frame.superior},
          {"medial view", -frame.lateral, frame.superior}};
}

Scene landmarkScene(const TriangleMesh& mesh, const LandmarkSet& landmarks, const AnatomicalFrame& frame,
                    const std::string& title, double superior_low, double superior_high) {
  Scene scene;
  scene.title = title;
  scene.meshes.push_back({mesh, kBone, 1.0, {}});
  MarkerLayer markers;
  markers.color = kLandmark;
  markers.radius = markerRadius(mesh, 0.012);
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
  const Eigen::Vector3d extent = mesh.extent();
  scene.legend.push_back(fmt::format("{}: {} vertices, {} faces, extent {:.1f} x {:.1f} x {:.1f} mm", mesh.origin,
                                     mesh.vertexCount(), mesh.faceCount(), extent.x(), extent.y(), extent.z()));
  scene.legend.push_back(fmt::format("{} landmarks (red spheres) from {}", landmarks.landmarks.size(), landmarks.origin));
  return scene;
}

std::vector<ViewSpec> summaryViews(const std::optional<AnatomicalFrame>& frame, std::size_t count,
                                   const TriangleMesh* mesh) {
  std::vector<ViewSpec> views;
  if (frame) {
    views = anatomicalViews(*frame);
  } else {
    // Round the coordinate axis along which the bone is longest (z for an ISB-style frame,
    // y for OpenSim's), as the anatomical views go round the superior axis.
    int up = 2;
    if (mesh != nullptr && mesh->vertexCount() > 0) {
      mesh->extent().maxCoeff(&up);
    }
    const int first = (up + 1) % 3, second = (up + 2) % 3;
    const char* names = "xyz";
    const Eigen::Vector3d up_axis = Eigen::Vector3d::Unit(up);
    for (const auto& [axis, sign] : {std::pair{first, 1.0}, std::pair{second, 1.0}, std::pair{first, -1.0},
                                     std::pair{second, -1.0}}) {
      views.push_back({fmt::format("view along {}{}", sign > 0 ? '+' : '-', names[axis]),
                       sign * Eigen::Vector3d::Unit(axis), up_axis});
    }
  }
  views.resize(std::min(count, views.size()));
  return views;
}

Scene overlayScene(const BoneImageData& bone) {
  const FitResult& fit = *bone.fit;
  const PointModel model = bone.model ? *bone.model : PointModel::fromSimilarity(fit);
  Scene scene;
  scene.title = fmt::format("{}: specimen mapped onto subject{}", bone.title.empty() ? bone.body : bone.title,
                            model.kind == ModelKind::Similarity ? "" : fmt::format(" ({})", modelKindName(model.kind)));
  std::optional<TriangleMesh> mapped;
  if (bone.specimen_mesh) {
    mapped = mapMesh(*bone.specimen_mesh, [&](const Eigen::Matrix3Xd& v) { return model.apply(v); }, model.mirrored());
  }
  if (bone.subject_mesh) {
    MeshLayer subject{*bone.subject_mesh, {0.89, 0.85, 0.79}, 1.0, {}};
    if (mapped) {
      // The subject's surface coloured by its distance to the mapped specimen: where the
      // fit holds and where the bones differ, at a glance.
      const SurfaceIndex index(*mapped);
      subject.vertex_values.reserve(static_cast<std::size_t>(subject.mesh.vertexCount()));
      for (Eigen::Index v = 0; v < subject.mesh.vertexCount(); ++v) {
        subject.vertex_values.push_back(index.closest(subject.mesh.vertices.col(v)).distance);
      }
      std::vector<double> sorted = subject.vertex_values;
      const auto p95 = sorted.begin() + static_cast<std::ptrdiff_t>(0.95 * static_cast<double>(sorted.size() - 1));
      std::nth_element(sorted.begin(), p95, sorted.end());
      scene.color_bar = ColorBar{"distance (mm)", 0.0, std::max(1.0, std::ceil(*p95))};
    }
    scene.meshes.push_back(subject);
  }
  if (mapped) scene.meshes.push_back({*mapped, {0.55, 0.55, 0.6}, 0.25, {}});
  const double r = (bone.subject_mesh ? markerRadius(*bone.subject_mesh) : 3.0);
  scene.markers.push_back(markersOf(*bone.subject_landmarks, nullptr, {0.85, 0.1, 0.1}, MarkerLayer::Shape::Sphere, r, true));
  scene.markers.push_back(
      markersOf(*bone.specimen_landmarks, &model, {0.1, 0.3, 0.95}, MarkerLayer::Shape::Cube, 0.8 * r, false));
  SegmentLayer residuals;
  residuals.color = {0.05, 0.05, 0.05};
  residuals.width = 3.0;
  std::vector<Eigen::Vector3d> from, to;
  for (const Landmark& s : bone.specimen_landmarks->landmarks) {
    const Landmark* t = bone.subject_landmarks->find(s.name);
    if (t == nullptr || !s.position.allFinite() || !t->position.allFinite()) continue;
    from.push_back(model.apply(s.position));
    to.push_back(t->position);
  }
  residuals.from.resize(3, static_cast<Eigen::Index>(from.size()));
  residuals.to.resize(3, static_cast<Eigen::Index>(to.size()));
  for (std::size_t i = 0; i < from.size(); ++i) {
    residuals.from.col(static_cast<Eigen::Index>(i)) = from[i];
    residuals.to.col(static_cast<Eigen::Index>(i)) = to[i];
  }
  residuals.over_surfaces = true;
  scene.segments.push_back(residuals);
  // Two views: the distance colours cover the whole surface, and the front and side show
  // where the bones differ; the attachment image goes all round.
  scene.views.assign(bone.views.begin(), bone.views.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(2, bone.views.size())));
  double model_rms = 0.0;
  for (std::size_t i = 0; i < from.size(); ++i) model_rms += (from[i] - to[i]).squaredNorm() / static_cast<double>(from.size());
  const std::string fit_line =
      model.kind == ModelKind::Similarity
          ? fmt::format("s = {:.4f}   det R = {:+.0f}{}   RMS residual = {:.2f} mm   ({} landmarks; lengths in mm)",
                        fit.transform.scale, fit.transform.determinant(), fit.mirrored ? " (mirror)" : "", fit.rms,
                        fit.usedLandmarks())
          : fmt::format("{} model{}   det of its linear part {:+.3f}{}   RMS residual = {:.2f} mm   ({} landmarks; the "
                        "similarity's s = {:.4f}; lengths in mm)",
                        modelKindName(model.kind),
                        model.kind == ModelKind::Affine ? std::string()
                                                        : fmt::format(" ({} centres, lambda {:.3g} mm)", model.centres.cols(),
                                                                      model.lambda),
                        model.determinant(), model.mirrored() ? " (mirror)" : "", std::sqrt(model_rms), from.size(),
                        fit.transform.scale);
  scene.legend = {
      fit_line,
      bone.specimen_mesh && bone.subject_mesh
          ? "subject bone coloured by its distance to the specimen bone mapped (translucent grey); red spheres: subject "
            "landmarks, blue cubes: specimen landmarks mapped; black lines: residuals"
          : "opaque: subject bone, red spheres: subject landmarks;  translucent: specimen bone mapped, blue cubes: "
            "specimen landmarks mapped;  black lines: residuals"};
  return scene;
}

/// @param label_muscles  the muscles to label (specimen or subject names); empty: all,
///                       when there are at most 30 points
Scene attachmentScene(const BoneImageData& bone, const ScaledAtlas& atlas, const std::vector<std::string>& label_muscles) {
  Scene scene;
  scene.title = fmt::format("{}: muscle attachments mapped onto the subject", bone.title.empty() ? bone.body : bone.title);
  if (bone.subject_mesh) scene.meshes.push_back({*bone.subject_mesh, {0.89, 0.85, 0.79}, 1.0, {}});
  MarkerLayer origins, insertions, vias;
  const double r = (bone.subject_mesh ? markerRadius(*bone.subject_mesh) : 3.0);
  origins.color = {0.9, 0.45, 0.0};
  insertions.color = {0.45, 0.1, 0.75};
  vias.color = {0.1, 0.55, 0.3};
  for (MarkerLayer* layer : {&origins, &insertions, &vias}) layer->radius = r;
  std::vector<std::pair<MarkerLayer*, std::pair<Eigen::Vector3d, std::string>>> entries;
  SegmentLayer lines;
  lines.color = {0.3, 0.3, 0.3};
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> segments;
  for (const ScaledMuscle& muscle : atlas.muscles) {
    const ScaledPoint* previous = nullptr;
    for (const ScaledPoint& p : muscle.points) {
      if (p.mapped && p.specimen_body == bone.body) {
        MarkerLayer* layer = p.role == "origin" ? &origins : (p.role == "insertion" ? &insertions : &vias);
        const bool chosen = label_muscles.empty() ||
                            std::find(label_muscles.begin(), label_muscles.end(), muscle.specimen_name) != label_muscles.end() ||
                            std::find(label_muscles.begin(), label_muscles.end(), muscle.subject_name) != label_muscles.end();
        entries.push_back({layer, {p.subject, chosen ? fmt::format("{} {}", muscle.subject_name, p.role) : std::string()}});
        if (previous != nullptr && previous->mapped && previous->specimen_body == bone.body) {
          segments.emplace_back(previous->subject, p.subject);
        }
      }
      previous = &p;
    }
  }
  for (MarkerLayer* layer : {&origins, &insertions, &vias}) {
    std::vector<std::pair<Eigen::Vector3d, std::string>> mine;
    for (const auto& [owner, entry] : entries) {
      if (owner == layer) mine.push_back(entry);
    }
    layer->points.resize(3, static_cast<Eigen::Index>(mine.size()));
    for (std::size_t i = 0; i < mine.size(); ++i) {
      layer->points.col(static_cast<Eigen::Index>(i)) = mine[i].first;
      layer->names.push_back(mine[i].second);
    }
    // Each point is labelled once, in the first panel that shows it, so that four panels
    // carry as many labels as one did.
    layer->show_labels = !label_muscles.empty() || entries.size() <= 60;
    layer->faint_when_hidden = true;
    if (!mine.empty()) scene.markers.push_back(*layer);
  }
  lines.from.resize(3, static_cast<Eigen::Index>(segments.size()));
  lines.to.resize(3, static_cast<Eigen::Index>(segments.size()));
  for (std::size_t i = 0; i < segments.size(); ++i) {
    lines.from.col(static_cast<Eigen::Index>(i)) = segments[i].first;
    lines.to.col(static_cast<Eigen::Index>(i)) = segments[i].second;
  }
  if (!segments.empty()) scene.segments.push_back(lines);
  scene.views = bone.views;
  scene.legend = {fmt::format("{} attachment points on this bone: orange = origins, purple = insertions, green = via "
                              "points; grey lines join consecutive points of a muscle on this bone",
                              entries.size()),
                  "pale: a point the bone hides in that panel; each point is named once, in the panel it faces most; "
                  "each muscle's other end lies on another bone"};
  return scene;
}

BarChart crossValidationChart(const BoneImageData& bone) {
  BarChart chart;
  const auto flagged = std::count_if(bone.crossval->folds.begin(), bone.crossval->folds.end(),
                                     [](const CrossValidationFold& f) { return f.flagged; });
  // "flagged" only when something is: a red that nothing shows would only puzzle.
  chart.title = fmt::format("{}: leave-one-out error per landmark{}", bone.title.empty() ? bone.body : bone.title,
                            flagged == 0 ? std::string(" (none flagged)")
                                         : fmt::format(" (red: flagged, {} of {})", flagged, bone.crossval->folds.size()));
  chart.x_title = "landmark left out";
  chart.y_title = "mm";
  chart.bar_legend = "distance error";
  chart.marker_legend = "predicted error";
  for (const CrossValidationFold& fold : bone.crossval->folds) {
    chart.bars.push_back({fold.name, fold.degenerate ? 0.0 : fold.distance,
                          fold.degenerate ? std::nan("") : fold.predicted_error, fold.flagged});
  }
  return chart;
}

}  // namespace osteoscale
