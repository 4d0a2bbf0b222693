#include "osteoscale/core/atomic_file.h"
#include "osteoscale/meshio/landmark_rules.h"
#include "osteoscale/scaling/scaling.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/render/render.h"
#include "osteoscale/render/summary_scenes.h"
#include "mesh_shapes.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <thread>

namespace osteoscale {
namespace {

namespace fs = std::filesystem;


class Render : public ::testing::Test {
 protected:
  void SetUp() override {
    ::unsetenv("DISPLAY");  // rendering must not need an X server
    dir_ = fs::temp_directory_path() / ("osteoscale-render-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (std::getenv("OSTEOSCALE_KEEP_RENDERS") == nullptr) fs::remove_all(dir_);
  }
  fs::path dir_;
};

struct PixelCounts {
  double background = 0.0;  // white
  double foreground = 0.0;
};

PixelCounts count(const RgbImage& image) {
  PixelCounts c;
  for (int row = 0; row < image.height; ++row) {
    for (int column = 0; column < image.width; ++column) {
      const Rgb p = image.at(column, row);
      if (p.r > 0.98 && p.g > 0.98 && p.b > 0.98) c.background += 1.0;
    }
  }
  c.background /= image.width * image.height;
  c.foreground = 1.0 - c.background;
  return c;
}

/// A leave-one-out style bar chart of @p bars, titled and with both legends.
BarChart errorChart(std::vector<Bar> bars) {
  BarChart chart;
  chart.title = "errors";
  chart.x_title = "landmark";
  chart.y_title = "mm";
  chart.bar_legend = "distance";
  chart.marker_legend = "predicted TRE";
  chart.bars = std::move(bars);
  return chart;
}

/// A 100 mm cube seen from the front and the side.
Scene cubeScene() {
  Scene scene;
  scene.title = "cube";
  scene.meshes.push_back({testing::makeCube(100.0), {0.89, 0.85, 0.79}, 1.0, {}});
  scene.views = {{"front", Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ()},
                 {"side", Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()}};
  return scene;
}

TEST_F(Render, SceneHasTheRequestedSizeAndIsNotBlank) {
  const Scene scene = cubeScene();
  const ImageSize size{640, 360};
  renderScene(scene, size, dir_ / "scene.png");
  const RgbImage image = readPng(dir_ / "scene.png");
  EXPECT_EQ(image.width, 640);
  EXPECT_EQ(image.height, 360);
  const PixelCounts c = count(image);
  EXPECT_GT(c.background, 0.4);
  EXPECT_LT(c.background, 0.95);
  EXPECT_GT(c.foreground, 0.05);
}

TEST_F(Render, AProjectedLandmarkHasTheLandmarksColour) {
  Scene scene;
  scene.meshes.push_back({testing::makeCube(100.0), {0.89, 0.85, 0.79}, 1.0, {}});
  MarkerLayer marker;
  marker.points.resize(3, 2);
  marker.points.col(0) = Eigen::Vector3d(50.0, 20.0, -30.0);  // on the +x face
  marker.points.col(1) = Eigen::Vector3d(50.0, -35.0, 25.0);
  marker.names = {"a", "b"};
  marker.color = {0.0, 0.2, 0.95};
  marker.radius = 6.0;
  marker.show_labels = false;
  scene.markers.push_back(marker);
  scene.views = {{"front", Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ()},
                 {"top", Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()}};
  const ImageSize size{800, 450};
  renderScene(scene, size, dir_ / "marker.png");
  const RgbImage image = readPng(dir_ / "marker.png");
  for (Eigen::Index i = 0; i < 2; ++i) {
    const Eigen::Vector2d pixel = projectToPixel(scene, size, 0, marker.points.col(i));
    const Rgb p = image.at(static_cast<int>(pixel.x()), static_cast<int>(pixel.y()));
    EXPECT_GT(p.b, 0.5) << "marker " << i << " at " << pixel.transpose();
    EXPECT_LT(p.r, 0.3) << "marker " << i;
  }
  // A point of the face away from the markers shows the bone colour, not the marker's.
  const Eigen::Vector2d face = projectToPixel(scene, size, 0, Eigen::Vector3d(50.0, 0.0, 0.0));
  const Rgb bone = image.at(static_cast<int>(face.x()), static_cast<int>(face.y()));
  EXPECT_GT(bone.r, 0.4);
  EXPECT_GT(bone.r, bone.b);
}

TEST(ColourBar, EveryColourIsSaturatedSoNoneReadsAsTheAtlasGrey) {
  // The map's middle used to be white (saturation 0), near 5 mm on an overlay, the same
  // to the eye as the translucent grey atlas bone.
  double least = 1.0;
  for (int i = 0; i <= 100; ++i) {
    const Rgb c = colorBarColor(i / 100.0);
    const double high = std::max({c.r, c.g, c.b}), low = std::min({c.r, c.g, c.b});
    least = std::min(least, (high - low) / high);
  }
  EXPECT_GT(least, 0.5);
  EXPECT_GT(colorBarColor(0.0).b, colorBarColor(0.0).r);  // blue near
  EXPECT_GT(colorBarColor(1.0).r, colorBarColor(1.0).b);  // red far
}

TEST_F(Render, ASegmentBehindAnOpaqueSurfaceIsDrawnOverIt) {
  // A fit's residual lines used to hide behind the opaque bone.
  Scene scene = cubeScene();
  scene.views.resize(1);
  SegmentLayer segment;
  segment.from = Eigen::Vector3d(-80.0, -30.0, 0.0);  // behind the cube, seen from +x
  segment.to = Eigen::Vector3d(-80.0, 30.0, 0.0);
  segment.color = {0.0, 0.0, 0.0};
  segment.width = 4.0;
  segment.over_surfaces = true;
  scene.segments.push_back(segment);
  const ImageSize size{800, 450};
  renderScene(scene, size, dir_ / "segment.png");
  const RgbImage image = readPng(dir_ / "segment.png");
  const Eigen::Vector2d middle = projectToPixel(scene, size, 0, Eigen::Vector3d(-80.0, 0.0, 0.0));
  const Rgb p = image.at(static_cast<int>(middle.x()), static_cast<int>(middle.y()));
  EXPECT_LT(p.r + p.g + p.b, 0.6) << "the segment's black, not the cube's face, at " << middle.transpose();
}

TEST_F(Render, LabelsOfPointsOutsideTheViewAreLeftOutNotPinnedToItsEdge) {
  // A partial view used to pin such labels to the panel's edge, overlapping and cut off.
  Scene scene = cubeScene();
  scene.views.resize(1);
  scene.focus.resize(3, 2);  // a close-up of the cube's upper half
  scene.focus.col(0) = Eigen::Vector3d(-50.0, -50.0, 0.0);
  scene.focus.col(1) = Eigen::Vector3d(50.0, 50.0, 50.0);
  MarkerLayer markers;
  markers.points.resize(3, 2);
  markers.points.col(0) = Eigen::Vector3d(50.0, 0.0, 30.0);   // in the view's upper half
  markers.points.col(1) = Eigen::Vector3d(50.0, 0.0, -400.0);  // far below it
  markers.names = {"inside", "outside"};
  markers.show_labels = true;
  scene.markers.push_back(markers);
  const RenderLayout layout = renderScene(scene, {800, 450}, dir_ / "partial.png");
  ASSERT_EQ(layout.labels.size(), 1u);
  EXPECT_EQ(layout.labels[0].text, "inside");
}

TEST_F(Render, VertexValuesAreDrawnThroughTheColourBarsMap) {
  // A cube whose vertices with z > 0 carry the bar's maximum and the others its minimum:
  // seen from the front, the top of its +x face is red and the bottom blue.
  Scene scene;
  MeshLayer cube{testing::makeCube(100.0), {0.89, 0.85, 0.79}, 1.0, {}};
  for (Eigen::Index v = 0; v < cube.mesh.vertexCount(); ++v) cube.vertex_values.push_back(cube.mesh.vertices(2, v) > 0 ? 4.0 : 0.0);
  scene.meshes.push_back(cube);
  scene.color_bar = ColorBar{"distance (mm)", 0.0, 4.0};
  scene.views = {{"front", Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ()}};
  const ImageSize size{800, 450};
  renderScene(scene, size, dir_ / "values.png");
  const RgbImage image = readPng(dir_ / "values.png");
  const Eigen::Vector2d top = projectToPixel(scene, size, 0, Eigen::Vector3d(50.0, 0.0, 45.0));
  const Eigen::Vector2d bottom = projectToPixel(scene, size, 0, Eigen::Vector3d(50.0, 0.0, -45.0));
  const Rgb high = image.at(static_cast<int>(top.x()), static_cast<int>(top.y()));
  const Rgb low = image.at(static_cast<int>(bottom.x()), static_cast<int>(bottom.y()));
  EXPECT_GT(high.r, high.b + 0.2) << high.r << " " << high.g << " " << high.b;
  EXPECT_GT(low.b, low.r + 0.2) << low.r << " " << low.g << " " << low.b;
  // The bar itself: a red pixel near its top at the right of the image.
  bool bar_red = false;
  for (int y = 0; y < size.height / 2; ++y) {
    for (int x = static_cast<int>(0.93 * size.width); x < size.width; ++x) {
      const Rgb p = image.at(x, y);
      bar_red = bar_red || (p.r > 0.6 && p.b < 0.3 && p.g < 0.3);
    }
  }
  EXPECT_TRUE(bar_red);
}

TEST_F(Render, LandmarkSceneDrawsLabels) {
  LandmarkSet set;
  set.origin = "points";
  set.landmarks.push_back({"corner_landmark", Eigen::Vector3d(50, 50, 50), 1.0, {}});
  const Scene scene = landmarkScene(testing::makeCube(100.0), set, AnatomicalFrame{}, "labels");
  ASSERT_EQ(scene.views.size(), 4u);  // anterior, lateral, posterior, medial
  renderScene(scene, {900, 400}, dir_ / "labels.png");
  const RgbImage image = readPng(dir_ / "labels.png");
  EXPECT_EQ(image.width, 900);
  EXPECT_LT(count(image).background, 0.97);
}

/// The palette colour nearest to @p pixel.
std::size_t nearest(const Rgb& pixel, const std::vector<Rgb>& palette) {
  std::size_t best = 0;
  double best2 = 1e9;
  for (std::size_t k = 0; k < palette.size(); ++k) {
    const double d2 = std::pow(pixel.r - palette[k].r, 2) + std::pow(pixel.g - palette[k].g, 2) +
                      std::pow(pixel.b - palette[k].b, 2);
    if (d2 < best2) {
      best2 = d2;
      best = k;
    }
  }
  return best;
}

/// A point @p depth inside @p mesh below vertex @p v (or the next vertex where the bone is
/// thick enough): along the inward normal of the face there, checked to lie inside and at
/// least 0.8 @p depth from every face.
Eigen::Vector3d sunk(const TriangleMesh& mesh, Eigen::Index v, double depth) {
  for (Eigen::Index k = v;; k = (k + 97) % mesh.vertexCount()) {
    const Eigen::Vector3d p = mesh.vertices.col(k);
    const SurfacePoint at = closestSurfacePoint(mesh, p);
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, at.face));
    const Eigen::Vector3d n = (mesh.vertices.col(mesh.faces(1, at.face)) - a)
                                  .cross(mesh.vertices.col(mesh.faces(2, at.face)) - a)
                                  .normalized();
    const Eigen::Vector3d inside = p - depth * n;
    const SurfacePoint surface = closestSurfacePoint(mesh, inside);
    const Eigen::Vector3d b = mesh.vertices.col(mesh.faces(0, surface.face));
    const Eigen::Vector3d m = (mesh.vertices.col(mesh.faces(1, surface.face)) - b)
                                  .cross(mesh.vertices.col(mesh.faces(2, surface.face)) - b);
    if (surface.distance > 0.8 * depth && (surface.position - inside).dot(m) > 0.0) return inside;
  }
}

TEST_F(Render, EveryAttachmentShowsItsColourInItsPanelAndNoLabelLeavesItsPanel) {
  // The attachment image's rules (MarkerLayer::faint_when_hidden) on a real bone: 48 points
  // all round the Visible Human tibia, as origins, insertions and via points, with names
  // as long as gait2392's, some sunk 6.4 mm into the bone (hidden from every side), in the four panels round
  // its long axis. In the panel that labels each point, the pixel at its centre has its
  // colour (its faint colour when every panel hides it), unless a marker nearer the camera
  // covers it there; and every label box lies inside its panel.
  const TriangleMesh tibia = readMesh(std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  Scene scene;
  scene.meshes.push_back({tibia, {0.89, 0.85, 0.79}, 1.0, {}});
  scene.views = summaryViews(std::nullopt, 4, &tibia);
  const std::vector<Rgb> colours{{0.9, 0.45, 0.0}, {0.45, 0.1, 0.75}, {0.1, 0.55, 0.3}};
  const double radius = 4.0;
  for (std::size_t l = 0; l < colours.size(); ++l) {
    MarkerLayer layer;
    layer.color = colours[l];
    layer.radius = radius;
    layer.faint_when_hidden = true;
    const Eigen::Index count = 16;
    layer.points.resize(3, count);
    for (Eigen::Index i = 0; i < count; ++i) {
      const Eigen::Index v = (static_cast<Eigen::Index>(l) * 4099 + i * 1871) % tibia.vertexCount();
      Eigen::Vector3d p = tibia.vertices.col(v);
      if (i % 8 == 7) p = sunk(tibia, v, 12.0);  // deeper than the 5 mm a point may lie under the surface and show
      layer.points.col(i) = p;
      layer.names.push_back("muscle_" + std::to_string(l * count + i) + (l == 0 ? "_r origin" : l == 1 ? "_r insertion" : "_r via2"));
    }
    scene.markers.push_back(layer);
  }
  const ImageSize size{1600, 900};
  const RenderLayout layout = renderScene(scene, size, dir_ / "attachments.png");
  const RgbImage image = readPng(dir_ / "attachments.png");
  std::vector<Rgb> palette = colours;
  for (const Rgb& c : colours) palette.push_back(faintColor(c));
  palette.push_back({0.89, 0.85, 0.79});  // the bone, lit
  palette.push_back({1.0, 1.0, 1.0});     // the background
  ASSERT_EQ(layout.markers.size(), 48u);
  // A marker's radius in pixels: the projection of a radius-long step along the view's up.
  // Each marker's pixel in every view, and a marker's radius in pixels per view (a
  // radius-long step along the view's up), computed once: projectToPixel() frames the
  // whole scene at each call.
  std::vector<double> radius_px;
  std::vector<std::vector<std::vector<Eigen::Vector2d>>> pixel_of(scene.views.size());  // [view][layer][point]
  for (std::size_t view = 0; view < scene.views.size(); ++view) {
    radius_px.push_back((projectToPixel(scene, size, view, Eigen::Vector3d::Zero()) -
                         projectToPixel(scene, size, view, radius * scene.views[view].up.normalized()))
                            .norm());
    for (const MarkerLayer& layer : scene.markers) {
      pixel_of[view].emplace_back();
      for (Eigen::Index i = 0; i < layer.points.cols(); ++i) {
        pixel_of[view].back().push_back(projectToPixel(scene, size, view, layer.points.col(i)));
      }
    }
  }
  int checked = 0, covered = 0, hidden_everywhere = 0;
  for (const RenderLayout::Marker& m : layout.markers) {
    const Eigen::Vector3d p = scene.markers[m.layer].points.col(static_cast<Eigen::Index>(m.index));
    const Eigen::Vector3d toward = scene.views[m.view].toward_camera.normalized();
    hidden_everywhere += m.hidden;
    EXPECT_EQ(m.hidden, m.index % 8 == 7) << "marker " << m.layer << "/" << m.index;  // only the sunk ones
    // Another marker whose disc covers this one's centre and whose sphere may reach nearer
    // the camera there (its centre less than a radius behind) may win that pixel.
    const bool other_on_top = std::any_of(layout.markers.begin(), layout.markers.end(), [&](const RenderLayout::Marker& o) {
      if (&o == &m) return false;
      const Eigen::Vector3d q = scene.markers[o.layer].points.col(static_cast<Eigen::Index>(o.index));
      return (pixel_of[m.view][o.layer][o.index] - m.pixel).norm() < radius_px[m.view] + 1.0 &&
             q.dot(toward) > p.dot(toward) - radius;
    });
    if (other_on_top) {
      ++covered;
      continue;
    }
    ++checked;
    const Rgb pixel = image.at(static_cast<int>(m.pixel.x()), static_cast<int>(m.pixel.y()));
    const std::size_t expected = m.hidden ? 3 + m.layer : m.layer;
    EXPECT_EQ(nearest(pixel, palette), expected)
        << "marker " << m.layer << "/" << m.index << " in view " << m.view << " at " << m.pixel.transpose()
        << ": pixel " << pixel.r << " " << pixel.g << " " << pixel.b;
  }
  EXPECT_EQ(hidden_everywhere, 6);  // the sunk ones, two per layer
  EXPECT_GE(checked, 40) << covered << " covered by nearer markers";
  ASSERT_EQ(layout.labels.size(), 48u);  // each point named once
  for (const RenderLayout::Label& label : layout.labels) {
    const auto& panel = layout.views[label.view];
    EXPECT_GE(label.x0, panel[0]) << label.text;
    EXPECT_LE(label.x1, panel[2]) << label.text;
    EXPECT_GE(label.y0, panel[1]) << label.text;
    EXPECT_LE(label.y1, panel[3]) << label.text;
    EXPECT_GE(label.x0, 0.0);
    EXPECT_LE(label.x1, size.width);
  }
  // The boxes are where the text is: every pixel of a label's text colour (0.7 of its
  // layer's, drawn bold) lies in some label box, away from the marker discs whose shading
  // can reach that colour too.
  std::vector<std::pair<Eigen::Vector2d, double>> discs;  // every marker in every view
  for (std::size_t view = 0; view < scene.views.size(); ++view) {
    for (const auto& layer : pixel_of[view]) {
      for (const Eigen::Vector2d& at : layer) discs.emplace_back(at, radius_px[view] + 2.0);
    }
  }
  int text_pixels = 0, stray = 0;
  for (int row = 0; row < image.height; ++row) {
    for (int column = 0; column < image.width; ++column) {
      const Rgb pixel = image.at(column, row);
      const bool text_colour = std::any_of(colours.begin(), colours.end(), [&](const Rgb& c) {
        return std::abs(pixel.r - 0.7 * c.r) < 0.02 && std::abs(pixel.g - 0.7 * c.g) < 0.02 &&
               std::abs(pixel.b - 0.7 * c.b) < 0.02;
      });
      if (!text_colour) continue;
      const Eigen::Vector2d at(column, row);
      if (std::any_of(discs.begin(), discs.end(), [&](const auto& d) { return (d.first - at).norm() < d.second; })) continue;
      ++text_pixels;
      const bool boxed = std::any_of(layout.labels.begin(), layout.labels.end(), [&](const RenderLayout::Label& l) {
        return column >= l.x0 - 1 && column <= l.x1 + 1 && row >= l.y0 - 1 && row <= l.y1 + 1;
      });
      stray += !boxed;
    }
  }
  EXPECT_GT(text_pixels, 48 * 20);  // the labels are drawn
  EXPECT_EQ(stray, 0) << "text pixels outside every label box";
  // No two labels overlap, and no label covers a marker's centre in the panel it is drawn in.
  for (std::size_t a = 0; a < layout.labels.size(); ++a) {
    for (std::size_t b = a + 1; b < layout.labels.size(); ++b) {
      const RenderLayout::Label &p = layout.labels[a], &q = layout.labels[b];
      EXPECT_FALSE(p.view == q.view && p.x0 < q.x1 && q.x0 < p.x1 && p.y0 < q.y1 && q.y0 < p.y1)
          << p.text << " overlaps " << q.text;
    }
  }
  for (const RenderLayout::Label& label : layout.labels) {
    for (const RenderLayout::Marker& m : layout.markers) {
      if (m.view != label.view) continue;
      EXPECT_FALSE(m.pixel.x() > label.x0 && m.pixel.x() < label.x1 && m.pixel.y() > label.y0 && m.pixel.y() < label.y1)
          << label.text << " covers marker " << m.layer << "/" << m.index;
    }
  }
}

TEST_F(Render, TheFemursAttachmentsEachShowInAPanelWithTheirLabelsInside) {
  // The image that had most femoral attachments hidden: gait2392's femur attachments
  // mapped onto the BMFToolkit right femur by the landmark similarity, in the four panels
  // of the subject's anatomical frame (its derivation). Every attachment shows in some
  // panel, with its colour at its pixel there unless a nearer marker covers it, and every
  // label box lies inside its panel.
  const std::string specimens = OSTEOSCALE_SPECIMENS;
  const LandmarkDerivation derivation = readLandmarkDerivation(specimens + "/vhf-right/femur_r.derive.toml");
  const TriangleMesh femur = readMesh(derivation.mesh, derivation.mesh_unit);
  const LandmarkSet subject = readLandmarks(specimens + "/vhf-right/femur_r.landmarks.csv");
  const LandmarkSet specimen = readLandmarks(specimens + "/gait2392-right/femur_r.landmarks.csv");
  const FitResult fit = fitSimilarity(matchLandmarks(specimen, subject));
  const ScaledAtlas atlas =
      scaleAtlas(readAtlasCsv(specimens + "/gait2392-right/muscle_attachments.csv", LengthUnit::Metre),
                 {{"femur_r", BoneMapping::fromFit(fit)}});
  BoneImageData bone;
  bone.body = "femur_r";
  bone.subject_mesh = &femur;
  bone.subject_landmarks = &subject;
  bone.specimen_landmarks = &specimen;
  bone.fit = &fit;
  bone.views = summaryViews(derivationFrame(derivation, femur), 4);
  const Scene scene = attachmentScene(bone, atlas, {});
  ASSERT_EQ(scene.views.size(), 4u);
  ASSERT_FALSE(scene.views[2].title.find("posterior") == std::string::npos);
  const ImageSize size{1600, 900};
  const RenderLayout layout = renderScene(scene, size, dir_ / "femur.png");
  const RgbImage image = readPng(dir_ / "femur.png");
  std::vector<Rgb> palette;
  for (const MarkerLayer& layer : scene.markers) palette.push_back(layer.color);
  for (const MarkerLayer& layer : scene.markers) palette.push_back(faintColor(layer.color));
  palette.push_back({0.89, 0.85, 0.79});
  palette.push_back({1.0, 1.0, 1.0});
  ASSERT_GT(layout.markers.size(), 20u);  // 26 points on the femur
  int hidden_everywhere = 0, checked = 0;
  for (const RenderLayout::Marker& m : layout.markers) {
    hidden_everywhere += m.hidden;
    const Eigen::Vector3d p = scene.markers[m.layer].points.col(static_cast<Eigen::Index>(m.index));
    const Eigen::Vector3d toward = scene.views[m.view].toward_camera.normalized();
    const double radius_px = (projectToPixel(scene, size, m.view, p) -
                              projectToPixel(scene, size, m.view, p + scene.markers[m.layer].radius * scene.views[m.view].up.normalized()))
                                 .norm();
    const bool covered = std::any_of(layout.markers.begin(), layout.markers.end(), [&](const RenderLayout::Marker& o) {
      const Eigen::Vector3d q = scene.markers[o.layer].points.col(static_cast<Eigen::Index>(o.index));
      return &o != &m && (projectToPixel(scene, size, m.view, q) - m.pixel).norm() < radius_px + 1.0 && q.dot(toward) > p.dot(toward) - scene.markers[o.layer].radius;
    });
    if (covered) continue;
    ++checked;
    const Rgb pixel = image.at(static_cast<int>(m.pixel.x()), static_cast<int>(m.pixel.y()));
    EXPECT_EQ(nearest(pixel, palette), m.hidden ? scene.markers.size() + m.layer : m.layer)
        << scene.markers[m.layer].names[m.index] << " in view " << m.view;
  }
  RecordProperty("hidden_everywhere", hidden_everywhere);
  EXPECT_LE(hidden_everywhere, 5);  // deeper than 5 mm under the subject's surface: drawn pale, named
  EXPECT_GE(checked, static_cast<int>(layout.markers.size()) / 2);  // the rest share pixels with a neighbour
  for (const RenderLayout::Label& label : layout.labels) {
    const auto& panel = layout.views[label.view];
    EXPECT_TRUE(label.x0 >= panel[0] && label.x1 <= panel[2] && label.y0 >= panel[1] && label.y1 <= panel[3]) << label.text;
  }
  EXPECT_EQ(layout.labels.size(), layout.markers.size());  // each named once
}

TEST_F(Render, BarChartIsNotBlankAndHighlightsAFlaggedBar) {
  const BarChart chart =
      errorChart({{"a", 2.0, 1.5, false}, {"b", 3.0, 2.0, false}, {"c", 12.0, 2.5, true}, {"d", 2.5, 1.0, false}});
  renderBarChart(chart, {800, 500}, dir_ / "chart.png");
  const RgbImage image = readPng(dir_ / "chart.png");
  EXPECT_EQ(image.width, 800);
  EXPECT_EQ(image.height, 500);
  const PixelCounts c = count(image);
  EXPECT_GT(c.foreground, 0.03);
  EXPECT_GT(c.background, 0.5);
  // Some pixels are the highlight red, some the ordinary blue.
  int red = 0, blue = 0;
  for (int row = 0; row < image.height; ++row) {
    for (int column = 0; column < image.width; ++column) {
      const Rgb p = image.at(column, row);
      if (p.r > 0.75 && p.g < 0.3 && p.b < 0.3) ++red;
      if (p.b > 0.6 && p.r < 0.4 && p.g < 0.6) ++blue;
    }
  }
  EXPECT_GT(red, 200);
  EXPECT_GT(blue, 200);
  // The legend, top right, where no bar reaches: its swatch is the bars' blue (it was
  // drawn black while the bars took their colours from a lookup table).
  int legend_blue = 0, legend_dark = 0;
  for (int row = 0; row < image.height / 8; ++row) {
    for (int column = 4 * image.width / 5; column < image.width; ++column) {
      const Rgb p = image.at(column, row);
      if (p.b > 0.6 && p.r < 0.4 && p.g < 0.6) ++legend_blue;
      if (p.r < 0.15 && p.g < 0.15 && p.b < 0.15) ++legend_dark;
    }
  }
  EXPECT_GT(legend_blue, 30);
  RecordProperty("legend dark pixels (text, border, the marker)", legend_dark);
}

// Each thread keeps one context for every image it draws (docs/rendering.md, "What a
// study's images cost"): what an image looks like must not depend on what that context drew
// before. A fresh context's first chart had been drawn with 8 samples a pixel, and the same
// chart after a scene with none, 3.7 % of its pixels different.
TEST_F(Render, AnImageIsTheSameInANewContextAsAfterOtherImages) {
  const BarChart chart =
      errorChart({{"medial_malleolus", 2.0, 1.5, false}, {"tibial_tuberosity", 12.0, 2.5, true}, {"d", 2.5, 1.0, false}});
  const Scene scene = cubeScene();
  // The window grows to the larger of each (800 x 360), and each image is drawn in its lower
  // left corner: the chart is lower than the scene and the scene narrower than the chart.
  const ImageSize chart_size{800, 300}, scene_size{640, 360};
  // A new thread is a new context, whichever tests ran before on this one.
  const auto on_a_new_thread = [](auto draw) { std::thread(draw).join(); };
  on_a_new_thread([&] { renderBarChart(chart, chart_size, dir_ / "chart_first.png"); });
  on_a_new_thread([&] { renderScene(scene, scene_size, dir_ / "scene_first.png"); });
  on_a_new_thread([&] {
    renderScene(scene, scene_size, dir_ / "scene_before.png");
    renderBarChart(chart, chart_size, dir_ / "chart_after.png");
    renderScene(scene, scene_size, dir_ / "scene_after.png");
  });
  const auto same_pixels = [&](const char* a, const char* b) {
    const RgbImage first = readPng(dir_ / a), second = readPng(dir_ / b);
    EXPECT_EQ(first.width, second.width);
    EXPECT_EQ(first.height, second.height);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < std::min(first.pixels.size(), second.pixels.size()); ++i) differ += first.pixels[i] != second.pixels[i];
    EXPECT_EQ(differ, 0u) << a << " and " << b;
  };
  same_pixels("chart_first.png", "chart_after.png");
  same_pixels("scene_first.png", "scene_after.png");
  same_pixels("scene_first.png", "scene_before.png");

  // A line chart is drawn with 8 samples a pixel, first or after a scene drawn with none.
  LineChart lines;
  lines.title = "accuracy";
  lines.series = {{"error", {3, 4, 5, 6}, {0.017, 0.013, 0.009, 0.0088}, {0.1, 0.1, 0.1}}};
  std::string line_first, line_after;
  on_a_new_thread([&] { line_first = lineChartPng(lines, {600, 400}); });
  on_a_new_thread([&] {
    renderScene(scene, scene_size, dir_ / "scene_before_lines.png");
    line_after = lineChartPng(lines, {600, 400});
  });
  writeFileAtomically(dir_ / "lines_first.png", line_first);
  writeFileAtomically(dir_ / "lines_after.png", line_after);
  same_pixels("lines_first.png", "lines_after.png");
}

// The pipeline hands each image's encoding and writing to an ImageWriter, which does it on
// another thread while the next image is drawn: the files must be those written directly,
// and a write that fails must fail wait(), naming its file.
TEST_F(Render, AnImageWriterWritesTheSamePixelsAndReportsAFailedWrite) {
  const Scene scene = cubeScene();
  BarChart chart;  // with no axis titles or legends, which VTK's column names had refused
  chart.title = "errors";
  chart.bars = {{"a", 2.0, 1.5, false}, {"b", 12.0, 2.5, true}};
  const ImageSize size{400, 300};
  renderScene(scene, size, dir_ / "scene_direct.png");
  renderBarChart(chart, size, dir_ / "chart_direct.png");
  {
    ImageWriter writer;
    renderScene(scene, size, dir_ / "scene_later.png", &writer);
    renderBarChart(chart, size, dir_ / "chart_later.png", &writer);
    writer.wait();
  }
  for (const char* name : {"scene", "chart"}) {
    const RgbImage direct = readPng(dir_ / (std::string(name) + "_direct.png"));
    const RgbImage later = readPng(dir_ / (std::string(name) + "_later.png"));
    EXPECT_EQ(later.width, 400) << name;
    EXPECT_EQ(later.height, 300) << name;
    EXPECT_TRUE(direct.pixels == later.pixels) << name;
  }
  ImageWriter writer;
  const fs::path nowhere = dir_ / "no such folder" / "scene.png";
  renderScene(scene, size, nowhere, &writer);
  renderScene(scene, size, dir_ / "written anyway.png", &writer);
  EXPECT_THROW_WITH(writer.wait(), IoError, "no such folder");
  EXPECT_TRUE(fs::exists(dir_ / "written anyway.png"));
  EXPECT_FALSE(fs::exists(nowhere));
  EXPECT_NO_THROW(writer.wait());  // each failure is reported once
}

TEST_F(Render, BadInputsAreErrors) {
  Scene empty;
  empty.views = {{"front", Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ()}};
  EXPECT_THROW_WITH(renderScene(empty, {100, 100}, dir_ / "x.png"), InvalidArgumentError, "nothing to render");
  Scene scene;
  scene.meshes.push_back({testing::makeCube(1.0), {}, 1.0, {}});
  EXPECT_THROW_WITH(renderScene(scene, {100, 100}, dir_ / "x.png"), InvalidArgumentError, "no views");
  scene.views = empty.views;
  EXPECT_THROW_WITH(renderScene(scene, {4, 100}, dir_ / "x.png"), InvalidArgumentError, "image size 4 x 100");
  EXPECT_FALSE(fs::exists(dir_ / "x.png"));
}

}  // namespace
}  // namespace osteoscale
