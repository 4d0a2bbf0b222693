#include "osteoscale/render.h"
#include "osteoscale/summary_scenes.h"
#include "mesh_shapes.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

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

TEST_F(Render, SceneHasTheRequestedSizeAndIsNotBlank) {
  Scene scene;
  scene.title = "test";
  scene.meshes.push_back({testing::makeCube(100.0), {0.89, 0.85, 0.79}, 1.0, {}});
  scene.views = {{"front", Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ()},
                 {"side", Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()}};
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
  ASSERT_EQ(scene.views.size(), 3u);
  renderScene(scene, {900, 400}, dir_ / "labels.png");
  const RgbImage image = readPng(dir_ / "labels.png");
  EXPECT_EQ(image.width, 900);
  EXPECT_LT(count(image).background, 0.97);
}

TEST_F(Render, BarChartIsNotBlankAndHighlightsAFlaggedBar) {
  BarChart chart;
  chart.title = "errors";
  chart.x_title = "landmark";
  chart.y_title = "mm";
  chart.bar_legend = "distance";
  chart.marker_legend = "predicted TRE";
  chart.bars = {{"a", 2.0, 1.5, false}, {"b", 3.0, 2.0, false}, {"c", 12.0, 2.5, true}, {"d", 2.5, 1.0, false}};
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
