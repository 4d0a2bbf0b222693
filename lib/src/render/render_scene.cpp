// 3-D summary scenes: meshes, markers, segments and text, in side-by-side views.

#include "osteoscale/render/render.h"

#include "osmesa_context.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>
#include <vtkActor.h>
#include <vtkCellArray.h>
#include <vtkDoubleArray.h>
#include <vtkIdTypeArray.h>
#include <vtkPoints.h>
#include <vtkActor2D.h>
#include <vtkCoordinate.h>
#include <vtkPolyDataMapper2D.h>
#include <vtkProperty2D.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCubeSource.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkLookupTable.h>
#include <vtkPointData.h>
#include <vtkPolyDataMapper.h>
#include <vtkScalarBarActor.h>
#include <vtkTextProperty.h>
#include <vtkGlyph3DMapper.h>
#include <vtkPolyDataNormals.h>
#include <vtkProperty.h>
#include <vtkRenderer.h>
#include <vtkRendererCollection.h>
#include <vtkSphereSource.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkTextRenderer.h>
#include <vtkStaticCellLocator.h>
#include <vtkAppendPolyData.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

namespace osteoscale {

namespace {

// Vertical layout of the window, as fractions of its height: the views sit between
// the legend band at the bottom and the title band at the top.
constexpr double kViewBottom = 0.16;
constexpr double kViewTop = 0.90;

/// The camera of one view, fixed by the scene's bounds.
struct ViewCamera {
  Eigen::Vector3d focal, toward, up, right;
  double parallel_scale = 1.0;  // half the view's height, mm
  double viewport[4] = {0, 0, 1, 1};  // x0, y0, x1, y1 as fractions of the window
};

std::vector<Eigen::Vector3d> scenePoints(const Scene& scene) {
  std::vector<Eigen::Vector3d> points;
  if (scene.focus.cols() > 0) {
    for (Eigen::Index i = 0; i < scene.focus.cols(); ++i) points.push_back(scene.focus.col(i));
    return points;
  }
  for (const MeshLayer& layer : scene.meshes) {
    for (Eigen::Index v = 0; v < layer.mesh.vertexCount(); ++v) points.push_back(layer.mesh.vertices.col(v));
  }
  for (const MarkerLayer& layer : scene.markers) {
    for (Eigen::Index i = 0; i < layer.points.cols(); ++i) {
      if (layer.points.col(i).allFinite()) points.push_back(layer.points.col(i));
    }
  }
  return points;
}

ViewCamera cameraFor(const Scene& scene, ImageSize size, std::size_t view) {
  const std::vector<Eigen::Vector3d> points = scenePoints(scene);
  if (points.empty()) throw InvalidArgumentError("nothing to render: the scene has no meshes or points");
  if (view >= scene.views.size()) throw InvalidArgumentError(fmt::format("the scene has no view {}", view));
  Eigen::Vector3d low = points.front(), high = points.front();
  for (const auto& p : points) {
    low = low.cwiseMin(p);
    high = high.cwiseMax(p);
  }
  const ViewSpec& spec = scene.views[view];
  ViewCamera camera;
  camera.focal = 0.5 * (low + high);
  camera.toward = spec.toward_camera.normalized();
  camera.up = (spec.up - spec.up.dot(camera.toward) * camera.toward).normalized();
  camera.right = camera.up.cross(camera.toward);
  double half_width = 1e-9, half_height = 1e-9;
  for (const auto& p : points) {
    half_width = std::max(half_width, std::abs((p - camera.focal).dot(camera.right)));
    half_height = std::max(half_height, std::abs((p - camera.focal).dot(camera.up)));
  }
  const double n = static_cast<double>(scene.views.size());
  camera.viewport[0] = static_cast<double>(view) / n;
  camera.viewport[1] = kViewBottom;
  camera.viewport[2] = static_cast<double>(view + 1) / n;
  camera.viewport[3] = kViewTop;
  const double aspect = (camera.viewport[2] - camera.viewport[0]) * size.width /
                        ((camera.viewport[3] - camera.viewport[1]) * size.height);
  camera.parallel_scale = 1.2 * std::max(half_height, half_width / aspect);  // a margin for labels
  return camera;
}

/// Where @p point appears through @p camera: pixel column from the left, row from the top.
Eigen::Vector2d pixelOf(const ViewCamera& camera, ImageSize size, const Eigen::Vector3d& point) {
  const double x0 = camera.viewport[0] * size.width, x1 = camera.viewport[2] * size.width;
  const double y0 = camera.viewport[1] * size.height, y1 = camera.viewport[3] * size.height;
  const double aspect = (x1 - x0) / (y1 - y0);
  const double u = (point - camera.focal).dot(camera.right) / (camera.parallel_scale * aspect);
  const double v = (point - camera.focal).dot(camera.up) / camera.parallel_scale;
  const double column = x0 + 0.5 * (1.0 + u) * (x1 - x0);
  const double row_from_bottom = y0 + 0.5 * (1.0 + v) * (y1 - y0);
  return {column, size.height - row_from_bottom};
}

/// The mesh of @p layer as VTK PolyData for drawing. The vertex coordinates are shared,
/// not copied: the layer outlives the render (VTK is told not to free them).
vtkSmartPointer<vtkPolyData> polyDataForDrawing(const MeshLayer& layer) {
  const TriangleMesh& mesh = layer.mesh;
  vtkNew<vtkDoubleArray> coordinates;
  coordinates->SetNumberOfComponents(3);
  coordinates->SetArray(const_cast<double*>(mesh.vertices.data()), 3 * mesh.vertexCount(), /*save=*/1);
  vtkNew<vtkPoints> points;
  points->SetData(coordinates);
  vtkNew<vtkIdTypeArray> offsets, connectivity;
  offsets->SetNumberOfValues(mesh.faceCount() + 1);
  connectivity->SetNumberOfValues(3 * mesh.faceCount());
  for (Eigen::Index f = 0; f <= mesh.faceCount(); ++f) offsets->SetValue(f, 3 * f);
  for (Eigen::Index k = 0; k < 3 * mesh.faceCount(); ++k) connectivity->SetValue(k, mesh.faces.data()[k]);
  vtkNew<vtkCellArray> triangles;
  triangles->SetData(offsets, connectivity);
  auto data = vtkSmartPointer<vtkPolyData>::New();
  data->SetPoints(points);
  data->SetPolys(triangles);
  return data;
}

/// Blue (low) through white to red (high), for distances: white is neither.
vtkSmartPointer<vtkLookupTable> divergingMap(const ColorBar& bar) {
  auto table = vtkSmartPointer<vtkLookupTable>::New();
  const int n = 256;
  table->SetNumberOfTableValues(n);
  table->SetTableRange(bar.min, bar.max);
  for (int i = 0; i < n; ++i) {
    const Rgb c = colorBarColor(static_cast<double>(i) / (n - 1));
    table->SetTableValue(i, c.r, c.g, c.b, 1.0);
  }
  const Rgb below = colorBarColor(0.0), above = colorBarColor(1.0);
  table->SetBelowRangeColor(below.r, below.g, below.b, 1.0);
  table->SetAboveRangeColor(above.r, above.g, above.b, 1.0);
  table->UseBelowRangeColorOn();
  table->UseAboveRangeColorOn();
  table->Build();
  return table;
}

/// @p layer ready to draw: its vertex values as scalars when the bar maps them, and smooth
/// normals (creases kept at 60 degrees). Computed once per image and shared by its views:
/// the normals of a 60k-triangle bone are most of what a view would otherwise redo.
vtkSmartPointer<vtkPolyData> shadedMesh(const MeshLayer& layer, const std::optional<ColorBar>& bar) {
  const vtkSmartPointer<vtkPolyData> data = polyDataForDrawing(layer);
  if (bar && static_cast<Eigen::Index>(layer.vertex_values.size()) == layer.mesh.vertexCount()) {
    vtkNew<vtkDoubleArray> values;
    values->SetName("value");
    for (double v : layer.vertex_values) values->InsertNextValue(v);
    data->GetPointData()->SetScalars(values);
  }
  vtkNew<vtkPolyDataNormals> normals;
  normals->SetInputData(data);
  normals->SetFeatureAngle(60.0);
  normals->ConsistencyOn();
  normals->Update();
  return normals->GetOutput();
}

void addMesh(vtkRenderer* renderer, const MeshLayer& layer, vtkPolyData* shaded, const std::optional<ColorBar>& bar) {
  const bool mapped = bar && static_cast<Eigen::Index>(layer.vertex_values.size()) == layer.mesh.vertexCount();
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(shaded);
  if (mapped) {
    mapper->SetLookupTable(divergingMap(*bar));
    mapper->SetScalarRange(bar->min, bar->max);
    mapper->ScalarVisibilityOn();
    mapper->SetColorModeToMapScalars();
  } else {
    mapper->ScalarVisibilityOff();
  }
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(layer.color.r, layer.color.g, layer.color.b);
  actor->GetProperty()->SetOpacity(layer.opacity);
  // A see-through layer (the mapped specimen over the subject) shows its front faces
  // only: one layer of it, the same in any drawing order, so no depth peeling is needed
  // (a large share of the overlay's time, for the same picture to the eye; docs/rendering.md).
  if (layer.opacity < 1.0) actor->GetProperty()->BackfaceCullingOn();
  actor->GetProperty()->SetSpecular(0.15);
  renderer->AddActor(actor);
}

/// Draws the points of @p layer whose @p drawn flag is set: as the layer says, or, when
/// @p faint, smaller, unlit and in faintColor(), for points that a surface hides. One
/// glyph mapper draws them all, one sphere or cube instanced at each point: an atlas of 48
/// points in four panels, shown and faint, had made some 300 actors of their own.
void addMarkers(vtkRenderer* renderer, const MarkerLayer& layer, const std::vector<bool>& drawn, bool faint) {
  const Rgb color = faint ? faintColor(layer.color) : layer.color;
  const double radius = faint ? 0.8 * layer.radius : layer.radius;
  vtkNew<vtkPoints> centres;
  for (Eigen::Index i = 0; i < layer.points.cols(); ++i) {
    const Eigen::Vector3d p = layer.points.col(i);
    if (p.allFinite() && drawn[static_cast<std::size_t>(i)]) centres->InsertNextPoint(p.x(), p.y(), p.z());
  }
  if (centres->GetNumberOfPoints() == 0) return;
  vtkNew<vtkPolyData> points;
  points->SetPoints(centres);
  vtkNew<vtkGlyph3DMapper> mapper;
  mapper->SetInputData(points);
  if (layer.shape == MarkerLayer::Shape::Sphere) {
    vtkNew<vtkSphereSource> sphere;
    sphere->SetRadius(radius);
    sphere->SetThetaResolution(24);
    sphere->SetPhiResolution(16);
    mapper->SetSourceConnection(sphere->GetOutputPort());
  } else {
    vtkNew<vtkCubeSource> cube;
    cube->SetXLength(1.6 * radius);
    cube->SetYLength(1.6 * radius);
    cube->SetZLength(1.6 * radius);
    mapper->SetSourceConnection(cube->GetOutputPort());
  }
  mapper->ScalingOff();
  mapper->OrientOff();
  mapper->ScalarVisibilityOff();
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(color.r, color.g, color.b);
  if (faint) {
    actor->GetProperty()->SetAmbient(1.0);
    actor->GetProperty()->SetDiffuse(0.0);
    actor->GetProperty()->SetSpecular(0.0);
  } else {
    actor->GetProperty()->SetAmbient(0.35);  // markers stay recognisable on the dark side
  }
  renderer->AddActor(actor);
}

/// How a view sees a marker (docs/rendering.md, "Panels, hidden points and labels").
enum class Sight {
  Shown,      ///< nothing opaque between its sphere's front point and the camera
  AtSurface,  ///< under the surface that faces the view, by at most kSurfaceDepth, and nothing else in front
  Hidden,     ///< behind the bone: drawn faintly
};

/// An atlas point mapped onto a subject rarely lies exactly on the subject's surface; one
/// at most this far under the surface that faces a view is drawn there as on it.
constexpr double kSurfaceDepth = 5.0;  // mm

/// Which markers the opaque surfaces hide from a view, by rays from the marker towards
/// the camera, cast against the scene's opaque meshes with VTK's static cell locator.
class Occlusion {
 public:
  explicit Occlusion(const Scene& scene) {
    vtkNew<vtkAppendPolyData> opaque;
    for (const MeshLayer& layer : scene.meshes) {
      if (layer.opacity >= 0.99 && layer.mesh.faceCount() > 0) opaque->AddInputData(polyDataForDrawing(layer));
    }
    if (opaque->GetNumberOfInputConnections(0) == 0) return;
    opaque->Update();
    surfaces_ = opaque->GetOutput();
    locator_->SetDataSet(surfaces_);
    locator_->BuildLocator();
    double bounds[6];
    surfaces_->GetBounds(bounds);
    reach_ = 2.0 * std::sqrt(std::pow(bounds[1] - bounds[0], 2) + std::pow(bounds[3] - bounds[2], 2) +
                             std::pow(bounds[5] - bounds[4], 2));
  }

  Sight sight(const Eigen::Vector3d& centre, double radius, const Eigen::Vector3d& toward_camera) const {
    if (surfaces_ == nullptr || !hit(centre + radius * toward_camera, toward_camera)) return Sight::Shown;
    // The first surface the ray from the centre crosses, and whether any lies beyond it.
    const std::optional<Eigen::Vector3d> first = hit(centre, toward_camera);
    if (first && (*first - centre).norm() <= kSurfaceDepth + radius &&
        !hit(*first + 1e-3 * reach_ * toward_camera, toward_camera)) {
      return Sight::AtSurface;
    }
    return Sight::Hidden;
  }

 private:
  /// The first crossing of the ray from @p from along @p direction with the surfaces.
  std::optional<Eigen::Vector3d> hit(const Eigen::Vector3d& from, const Eigen::Vector3d& direction) const {
    Eigen::Vector3d start = from, end = from + reach_ * direction, at;
    double t = 0.0, pcoords[3];
    int sub = 0;
    if (locator_->IntersectWithLine(start.data(), end.data(), 0.0, t, at.data(), pcoords, sub) == 0) return std::nullopt;
    return at;
  }

  vtkSmartPointer<vtkPolyData> surfaces_;
  vtkNew<vtkStaticCellLocator> locator_;
  double reach_ = 0.0;
};

/// A label to place: the marker's pixel (column, row from the top) and its text.
struct PendingLabel {
  Eigen::Vector2d anchor;
  std::string text;
  Rgb color;
};

/// A box in pixels, rows from the top.
struct PixelBox {
  double x0, y0, x1, y1;
  bool overlaps(const PixelBox& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
};

/// A label's text actor: bold, in a darker shade of its marker's colour, on a
/// translucent white background.
vtkSmartPointer<vtkTextActor> labelActor(const PendingLabel& label, int font_size) {
  vtkNew<vtkTextActor> actor;
  actor->SetInput(label.text.c_str());
  vtkTextProperty* property = actor->GetTextProperty();
  property->SetFontSize(font_size);
  property->SetColor(label.color.r * 0.7, label.color.g * 0.7, label.color.b * 0.7);
  property->SetBackgroundColor(1.0, 1.0, 1.0);
  property->SetBackgroundOpacity(0.75);
  property->BoldOn();
  return actor.Get();
}

/// Where a label of @p width x @p height pixels goes: right of its marker, then left, each
/// nudged down and up, until it overlaps no label placed before it and no marker's
/// centre; in a crowd, the least bad, a marker never covered while some candidate covers
/// none. Always inside @p panel, 3 pixels clear of its edge.
PixelBox labelBox(const Eigen::Vector2d& anchor, double width, double height, int font_size, const PixelBox& panel,
                  const std::vector<PixelBox>& placed, const std::vector<PixelBox>& obstacles) {
  constexpr double kMargin = 3.0;
  const auto clamp_into_panel = [&](double x, double y) {
    x = std::clamp(x, panel.x0 + kMargin, std::max(panel.x0 + kMargin, panel.x1 - kMargin - width));
    y = std::clamp(y, panel.y0 + kMargin, std::max(panel.y0 + kMargin, panel.y1 - kMargin - height));
    return PixelBox{x, y, x + width, y + height};
  };
  const double y_natural = anchor.y() - 0.5 * height;
  const double x_right = anchor.x() + 0.9 * font_size, x_left = anchor.x() - 0.9 * font_size - width;
  // A candidate's cost: the markers it would cover, then the labels it would overlap.
  const auto cost = [&](const PixelBox& b) {
    const auto markers = std::count_if(obstacles.begin(), obstacles.end(), [&](const PixelBox& o) { return o.overlaps(b); });
    const auto others = std::count_if(placed.begin(), placed.end(), [&](const PixelBox& o) { return o.overlaps(b); });
    return std::pair{markers, others};
  };
  PixelBox box = clamp_into_panel(x_right, y_natural);
  auto box_cost = cost(box);
  for (int attempt = 0; attempt < 160 && box_cost != std::pair<std::ptrdiff_t, std::ptrdiff_t>{0, 0}; ++attempt) {
    const double x = attempt % 2 == 0 ? x_right : x_left;
    const int step = attempt / 2;
    const double shift = 0.55 * height * ((step + 1) / 2) * (step % 2 == 1 ? 1.0 : -1.0);
    const PixelBox candidate = clamp_into_panel(x, y_natural + shift);
    const auto candidate_cost = cost(candidate);
    if (candidate_cost < box_cost) {
      box = candidate;
      box_cost = candidate_cost;
    }
  }
  return box;
}

/// The leader lines, grey, in display coordinates.
vtkSmartPointer<vtkActor2D> leaderActor(vtkPoints* points, vtkCellArray* lines) {
  vtkNew<vtkPolyData> data;
  data->SetPoints(points);
  data->SetLines(lines);
  vtkNew<vtkCoordinate> display;
  display->SetCoordinateSystemToDisplay();
  vtkNew<vtkPolyDataMapper2D> mapper;
  mapper->SetInputData(data);
  mapper->SetTransformCoordinate(display);
  vtkNew<vtkActor2D> actor;
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(0.35, 0.35, 0.35);
  return actor.Get();
}

/// Places labels beside their markers inside @p panel (labelBox()); a leader line joins a
/// label that had to move to its marker. Each box is the text renderer's own measure of
/// the text, so that nothing is clipped at the panel's edge. Text is drawn in @p labels,
/// over the surfaces and markers; the leader lines in @p leaders, over the surfaces but
/// under the markers.
std::vector<RenderLayout::Label> placeLabels(vtkRenderer* labels, vtkRenderer* leaders, std::vector<PendingLabel> pending, int font_size,
                                             ImageSize size, const PixelBox& panel, const std::vector<PixelBox>& obstacles,
                                             int dpi) {
  std::sort(pending.begin(), pending.end(),
            [](const PendingLabel& a, const PendingLabel& b) { return a.anchor.y() < b.anchor.y(); });
  std::vector<PixelBox> placed;
  std::vector<RenderLayout::Label> layout;
  vtkNew<vtkPoints> leader_points;
  vtkNew<vtkCellArray> leader_lines;
  vtkTextRenderer* measure = vtkTextRenderer::GetInstance();
  for (const PendingLabel& label : pending) {
    const vtkSmartPointer<vtkTextActor> actor = labelActor(label, font_size);
    int extent[4] = {0, 0, 0, 0};  // xmin, xmax, ymin, ymax about the anchor, pixels
    if (measure == nullptr || !measure->GetBoundingBox(actor->GetTextProperty(), label.text, extent, dpi)) {
      extent[1] = static_cast<int>(0.62 * font_size * static_cast<double>(label.text.size()));
      extent[3] = static_cast<int>(1.3 * font_size);
    }
    const double width = extent[1] - extent[0] + 1.0, height = extent[3] - extent[2] + 1.0;
    const PixelBox box = labelBox(label.anchor, width, height, font_size, panel, placed, obstacles);
    placed.push_back(box);
    actor->SetDisplayPosition(static_cast<int>(std::lround(box.x0)) - extent[0],
                              size.height - static_cast<int>(std::lround(box.y1)) - extent[2]);
    labels->AddActor2D(actor);
    layout.push_back({label.text, 0, box.x0, box.y0, box.x1, box.y1});
    const double box_x = box.x0 > label.anchor.x() ? box.x0 : box.x1;
    const double y_natural = label.anchor.y() - 0.5 * height;
    if (std::abs(box.y0 - y_natural) > 0.25 * height || std::abs(box_x - label.anchor.x()) > 1.5 * font_size) {
      const vtkIdType a = leader_points->InsertNextPoint(label.anchor.x(), size.height - label.anchor.y(), 0.0);
      const vtkIdType b = leader_points->InsertNextPoint(box_x, size.height - 0.5 * (box.y0 + box.y1), 0.0);
      const vtkIdType ids[2] = {a, b};
      leader_lines->InsertNextCell(2, ids);
    }
  }
  if (leader_lines->GetNumberOfCells() > 0) leaders->AddActor2D(leaderActor(leader_points, leader_lines));
  return layout;
}

void addSegments(vtkRenderer* renderer, const SegmentLayer& layer) {
  vtkNew<vtkPoints> points;
  vtkNew<vtkCellArray> lines;
  for (Eigen::Index i = 0; i < layer.from.cols(); ++i) {
    if (!layer.from.col(i).allFinite() || !layer.to.col(i).allFinite()) continue;
    const vtkIdType a = points->InsertNextPoint(layer.from(0, i), layer.from(1, i), layer.from(2, i));
    const vtkIdType b = points->InsertNextPoint(layer.to(0, i), layer.to(1, i), layer.to(2, i));
    const vtkIdType ids[2] = {a, b};
    lines->InsertNextCell(2, ids);
  }
  vtkNew<vtkPolyData> data;
  data->SetPoints(points);
  data->SetLines(lines);
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(data);
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(layer.color.r, layer.color.g, layer.color.b);
  actor->GetProperty()->SetLineWidth(static_cast<float>(layer.width));
  actor->GetProperty()->LightingOff();
  renderer->AddActor(actor);
}

vtkNew<vtkTextActor> textActor(const std::string& content, double x, double y, int font_size, bool bold) {
  vtkNew<vtkTextActor> actor;
  actor->SetInput(content.c_str());
  actor->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  actor->SetPosition(x, y);
  actor->GetTextProperty()->SetFontSize(font_size);
  actor->GetTextProperty()->SetColor(0.1, 0.1, 0.1);
  actor->GetTextProperty()->SetBold(bold);
  return actor;
}

/// hidden[layer][view][point]: whether the surfaces hide a marker in a view.
using MarkerVisibility = std::vector<std::vector<std::vector<bool>>>;

/// Which view shows and labels each marker (RenderLayout::Marker), before any drawing: of
/// the views that show it, the one it faces most, where it lies farthest in front of the
/// scene's centre (an anterior point, in the anterior view). A point just under the
/// surface is shown (Sight::AtSurface).
MarkerVisibility placeMarkers(const Scene& scene, ImageSize size, const std::vector<ViewCamera>& cameras,
                              RenderLayout& layout) {
  const Occlusion occlusion(scene);
  MarkerVisibility hidden(scene.markers.size());
  for (std::size_t l = 0; l < scene.markers.size(); ++l) {
    const MarkerLayer& layer = scene.markers[l];
    const auto n = static_cast<std::size_t>(layer.points.cols());
    hidden[l].assign(scene.views.size(), std::vector<bool>(n, false));
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = layer.points.col(static_cast<Eigen::Index>(i));
      if (!p.allFinite()) continue;
      RenderLayout::Marker marker;
      marker.layer = l;
      marker.index = i;
      if (layer.faint_when_hidden) {
        for (std::size_t k = 0; k < scene.views.size(); ++k) {
          hidden[l][k][i] = occlusion.sight(p, layer.radius, cameras[k].toward) == Sight::Hidden;
        }
        marker.view = scene.views.size();
        double best_front = -std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; k < scene.views.size(); ++k) {
          const double front = (p - cameras[k].focal).dot(cameras[k].toward);
          if (!hidden[l][k][i] && front > best_front) {
            best_front = front;
            marker.view = k;
          }
        }
        marker.hidden = marker.view == scene.views.size();
        if (marker.hidden) marker.view = 0;
      }
      marker.pixel = pixelOf(cameras[marker.view], size, p);
      marker.color = marker.hidden ? faintColor(layer.color) : layer.color;
      marker.depth = (p - cameras[marker.view].focal).dot(cameras[marker.view].toward);
      layout.markers.push_back(marker);
    }
  }
  return hidden;
}

vtkSmartPointer<vtkScalarBarActor> colorBarActor(const ColorBar& color_bar, int font_size) {
  vtkNew<vtkScalarBarActor> bar;
  bar->SetLookupTable(divergingMap(color_bar));
  bar->SetTitle(color_bar.title.c_str());
  bar->SetNumberOfLabels(static_cast<int>(std::min(11.0, color_bar.max - color_bar.min + 1.0)));
  bar->SetLabelFormat("%.0f");
  bar->SetOrientationToVertical();
  bar->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  bar->GetPositionCoordinate()->SetValue(0.935, kViewBottom + 0.05);
  bar->SetWidth(0.05);
  bar->SetHeight(kViewTop - kViewBottom - 0.1);
  bar->SetUnconstrainedFontSize(true);
  for (vtkTextProperty* property : {bar->GetTitleTextProperty(), bar->GetLabelTextProperty()}) {
    property->SetColor(0.1, 0.1, 0.1);
    property->SetFontSize(font_size);
    property->BoldOff();
    property->ItalicOff();
    property->ShadowOff();
  }
  return bar.Get();
}

/// A full-window background renderer for the titles, the legend and the colour bar.
vtkSmartPointer<vtkRenderer> overlayRenderer(const Scene& scene, const render_detail::SharedWindow& shared,
                                             int font_size) {
  vtkNew<vtkRenderer> overlay;
  overlay->SetBackground(1.0, 1.0, 1.0);
  overlay->SetViewport(shared.viewport(0, 0, 1, 1).data());
  overlay->SetLayer(0);
  overlay->InteractiveOff();
  if (!scene.title.empty()) overlay->AddActor2D(textActor(scene.title, 0.01, 0.955, static_cast<int>(1.5 * font_size), true));
  for (std::size_t k = 0; k < scene.views.size(); ++k) {
    const double x = (static_cast<double>(k) + 0.02) / static_cast<double>(scene.views.size());
    overlay->AddActor2D(textActor(scene.views[k].title, x, kViewTop + 0.015, static_cast<int>(1.2 * font_size), true));
  }
  double y = kViewBottom - 0.035;
  for (const std::string& line : scene.legend) {
    overlay->AddActor2D(textActor(line, 0.01, y, font_size, false));
    y -= 0.032;
  }
  if (scene.color_bar) overlay->AddActor2D(colorBarActor(*scene.color_bar, font_size));
  return overlay.Get();
}

/// What every view of one image draws from.
struct ViewDrawing {
  const Scene& scene;
  ImageSize size;
  const render_detail::SharedWindow& shared;
  const std::vector<vtkSmartPointer<vtkPolyData>>& shaded;  ///< per mesh layer
  const MarkerVisibility& hidden;
  int font_size;
};

/// View @p k's markers: drawn where shown and, for a layer that hides markers, faint over
/// the surfaces where hidden; each marker's centre is returned as an obstacle to labels.
std::vector<PixelBox> addViewMarkers(const ViewDrawing& d, const ViewCamera& camera, std::size_t k,
                                     const RenderLayout& layout, vtkRenderer* renderer, vtkRenderer* labels) {
  std::vector<PixelBox> obstacles;
  for (std::size_t l = 0; l < d.scene.markers.size(); ++l) {
    const MarkerLayer& layer = d.scene.markers[l];
    const std::vector<bool>& hidden_here = d.hidden[l][k];
    std::vector<bool> shown(hidden_here.size());
    for (std::size_t i = 0; i < shown.size(); ++i) shown[i] = !hidden_here[i];
    addMarkers(renderer, layer, shown, false);
    if (layer.faint_when_hidden) {
      // The faint ones over the surfaces, and the shown ones again with them (those just
      // under the surface too), so that where a faint marker behind the bone and a shown
      // one in front share pixels, depth keeps the shown one on top.
      addMarkers(labels, layer, hidden_here, true);
      addMarkers(labels, layer, shown, false);
    }
    const double radius_px = layer.radius / camera.parallel_scale * 0.5 * (layout.views[k][3] - layout.views[k][1]);
    const double half = std::max(2.0, 0.6 * radius_px);
    for (Eigen::Index i = 0; i < layer.points.cols(); ++i) {
      if (!layer.points.col(i).allFinite()) continue;
      const Eigen::Vector2d at = pixelOf(camera, d.size, layer.points.col(i));
      obstacles.push_back({at.x() - half, at.y() - half, at.x() + half, at.y() + half});
    }
  }
  return obstacles;
}

/// The names view @p k labels: a layer that hides markers labels each once, where it
/// shows; the others label every view.
std::vector<PendingLabel> viewLabels(const ViewDrawing& d, const ViewCamera& camera, std::size_t k,
                                     const RenderLayout& layout) {
  std::vector<PendingLabel> pending;
  for (const RenderLayout::Marker& marker : layout.markers) {
    const MarkerLayer& layer = d.scene.markers[marker.layer];
    const std::string& name = marker.index < layer.names.size() ? layer.names[marker.index] : std::string();
    if (!layer.show_labels || name.empty() || (layer.faint_when_hidden && marker.view != k)) continue;
    pending.push_back({pixelOf(camera, d.size, layer.points.col(static_cast<Eigen::Index>(marker.index))), name,
                       layer.color});
  }
  return pending;
}

void pointCamera(vtkRenderer* renderer, const ViewCamera& camera) {
  vtkCamera* vtk_camera = renderer->GetActiveCamera();
  vtk_camera->ParallelProjectionOn();
  const Eigen::Vector3d position = camera.focal + 10.0 * camera.parallel_scale * camera.toward;
  vtk_camera->SetFocalPoint(camera.focal.data());
  vtk_camera->SetPosition(position.data());
  vtk_camera->SetViewUp(camera.up.data());
  vtk_camera->SetParallelScale(camera.parallel_scale);
  renderer->ResetCameraClippingRange();
}

/// One view: its surfaces, segments and markers, and its labels on a layer of their own,
/// drawn over the surfaces with the same camera, so that the bone never hides a name.
void addView(const ViewDrawing& d, const ViewCamera& camera, std::size_t k, RenderLayout& layout) {
  vtkNew<vtkRenderer> renderer;
  renderer->SetLayer(1);
  const std::array<double, 4> viewport =
      d.shared.viewport(camera.viewport[0], camera.viewport[1], camera.viewport[2], camera.viewport[3]);
  renderer->SetViewport(viewport.data());
  renderer->SetBackground(1.0, 1.0, 1.0);
  for (std::size_t m = 0; m < d.scene.meshes.size(); ++m) addMesh(renderer, d.scene.meshes[m], d.shaded[m], d.scene.color_bar);
  vtkNew<vtkRenderer> labels;
  labels->SetLayer(2);
  labels->SetViewport(viewport.data());
  labels->SetActiveCamera(renderer->GetActiveCamera());
  labels->InteractiveOff();
  // Segments over the surfaces (a fit's residuals) go on the labels' layer: behind an
  // opaque bone they hid.
  for (const SegmentLayer& layer : d.scene.segments) addSegments(layer.over_surfaces ? labels.Get() : renderer.Get(), layer);
  const std::vector<PixelBox> obstacles = addViewMarkers(d, camera, k, layout, renderer, labels);
  const auto& rect = layout.views[k];
  // A label whose point lies outside the panel (a partial view) is left out and counted:
  // pinned to the panel's edge it named nothing there, and overlapped the others.
  std::vector<PendingLabel> pending = viewLabels(d, camera, k, layout);
  const auto outside = std::remove_if(pending.begin(), pending.end(), [&](const PendingLabel& label) {
    return label.anchor.x() < rect[0] || label.anchor.x() > rect[2] || label.anchor.y() < rect[1] ||
           label.anchor.y() > rect[3];
  });
  const auto left_out = static_cast<std::size_t>(pending.end() - outside);
  pending.erase(outside, pending.end());
  if (left_out > 0) {
    vtkNew<vtkTextActor> note = textActor(
        fmt::format("{} labelled point{} outside this view", left_out, left_out == 1 ? "" : "s"), 0.02, 0.02,
        d.font_size, false);
    note->GetTextProperty()->SetBackgroundColor(1.0, 1.0, 1.0);
    note->GetTextProperty()->SetBackgroundOpacity(0.75);
    labels->AddActor2D(note);
  }
  for (RenderLayout::Label& label : placeLabels(labels, renderer, pending, d.font_size, d.size,
                                                PixelBox{rect[0], rect[1], rect[2], rect[3]}, obstacles,
                                                d.shared.get()->GetDPI())) {
    label.view = k;
    layout.labels.push_back(label);
  }
  pointCamera(renderer, camera);
  d.shared.get()->AddRenderer(renderer);
  d.shared.get()->AddRenderer(labels);
}

}  // namespace

Rgb colorBarColor(double t) {
  // Blue (near) through teal, green, yellow and orange to red (far), every colour along
  // the way at least half saturated (a test holds it): the blue-white-red map it replaces
  // was white at its middle, which read as the translucent grey atlas bone.
  static constexpr std::array<Rgb, 6> kStops{{{0.15, 0.30, 0.75},
                                              {0.10, 0.62, 0.78},
                                              {0.40, 0.75, 0.30},
                                              {0.95, 0.82, 0.15},
                                              {0.95, 0.45, 0.10},
                                              {0.72, 0.08, 0.10}}};
  const double x = std::clamp(t, 0.0, 1.0) * (kStops.size() - 1);
  const std::size_t k = std::min(kStops.size() - 2, static_cast<std::size_t>(x));
  const double f = x - static_cast<double>(k);
  const Rgb& a = kStops[k];
  const Rgb& b = kStops[k + 1];
  return {a.r + f * (b.r - a.r), a.g + f * (b.g - a.g), a.b + f * (b.b - a.b)};
}

Eigen::Vector2d projectToPixel(const Scene& scene, ImageSize size, std::size_t view, const Eigen::Vector3d& point) {
  return pixelOf(cameraFor(scene, size, view), size, point);
}

Rgb faintColor(const Rgb& color) {
  // Most of the way to white: a hidden point reads as "behind", and its role's hue stays.
  return {0.4 * color.r + 0.6, 0.4 * color.g + 0.6, 0.4 * color.b + 0.6};
}

RenderLayout renderScene(const Scene& scene, ImageSize size, const std::filesystem::path& png, ImageWriter* writer) {
  if (scene.views.empty()) throw InvalidArgumentError("nothing to render: the scene has no views");
  const render_detail::SharedWindow shared(size.width, size.height);
  vtkGenericOpenGLRenderWindow* window = shared.get();
  const int font_size = std::max(10, size.height / 60);
  RenderLayout layout;
  std::vector<ViewCamera> cameras;
  for (std::size_t k = 0; k < scene.views.size(); ++k) {
    cameras.push_back(cameraFor(scene, size, k));
    const double* v = cameras.back().viewport;
    layout.views.push_back({v[0] * size.width, (1.0 - v[3]) * size.height, v[2] * size.width, (1.0 - v[1]) * size.height});
  }
  const MarkerVisibility hidden = placeMarkers(scene, size, cameras, layout);
  window->SetNumberOfLayers(3);
  window->AddRenderer(overlayRenderer(scene, shared, font_size));
  std::vector<vtkSmartPointer<vtkPolyData>> shaded;
  for (const MeshLayer& layer : scene.meshes) shaded.push_back(shadedMesh(layer, scene.color_bar));
  const ViewDrawing drawing{scene, size, shared, shaded, hidden, font_size};
  for (std::size_t k = 0; k < scene.views.size(); ++k) addView(drawing, cameras[k], k, layout);
  window->Render();
  shared.writePng(png, writer);
  return layout;
}

}  // namespace osteoscale
