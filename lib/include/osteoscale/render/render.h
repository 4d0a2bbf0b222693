#pragma once
/// @file render.h
/// Summary images, rendered off-screen with VTK through OSMesa: no X server, and
/// DISPLAY may be unset. Cameras are parallel projections placed deterministically from
/// the bounds of what is drawn, so the same inputs give the same picture.

#include "osteoscale/meshio/mesh.h"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <filesystem>
#include <future>
#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

/// A colour, each channel in [0, 1].
struct Rgb {
  double r = 0.0, g = 0.0, b = 0.0;
};

/// A surface to draw.
struct MeshLayer {
  TriangleMesh mesh;
  Rgb color{0.89, 0.85, 0.79};
  double opacity = 1.0;
  /// One value per vertex, drawn through Scene::color_bar's map instead of `color`;
  /// empty: the flat colour.
  std::vector<double> vertex_values;
};

/// The colour map of the meshes' vertex values, shown as a bar with its title: from
/// blue at `min` through white to red at `max` (values beyond are clamped).
struct ColorBar {
  std::string title;
  double min = 0.0;
  double max = 1.0;
};

/// The colour of @p t in [0, 1] along a colour bar: blue through green and yellow to red,
/// every colour saturated, so that none reads as the grey of a translucent atlas bone
/// (docs/rendering.md).
Rgb colorBarColor(double t);

/// Points drawn as spheres or cubes, optionally labelled.
struct MarkerLayer {
  enum class Shape { Sphere, Cube };
  std::vector<std::string> names;  ///< one per point; labels are drawn where show_labels (an empty name: none)
  Eigen::Matrix3Xd points;         ///< mm
  Rgb color{0.85, 0.1, 0.1};
  Shape shape = Shape::Sphere;
  double radius = 3.0;             ///< mm
  bool show_labels = true;
  /// Per view, a marker that the scene's opaque meshes hide (its sphere's front point lies
  /// behind a surface, seen from that view) is drawn faintly over the surfaces and not
  /// labelled, and each marker is labelled once, in the first view that shows it: with
  /// views all round a bone, every point on it shows somewhere (docs/rendering.md).
  bool faint_when_hidden = false;
};

/// Straight segments from[i] -> to[i].
struct SegmentLayer {
  Eigen::Matrix3Xd from;
  Eigen::Matrix3Xd to;
  Rgb color{0.1, 0.1, 0.1};
  double width = 2.0;  ///< pixels
  /// Drawn over the surfaces, as a fit's residuals are, so that a bone does not hide them;
  /// otherwise hidden where a surface lies in front (a muscle's line behind the bone).
  bool over_surfaces = false;
};

/// One view of the scene: the camera looks along -toward_camera with @c up upward.
struct ViewSpec {
  std::string title;
  Eigen::Vector3d toward_camera = Eigen::Vector3d::UnitX();
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
};

/// Everything drawn in one image; the views are laid out side by side.
struct Scene {
  std::string title;
  std::vector<MeshLayer> meshes;
  std::vector<MarkerLayer> markers;
  std::vector<SegmentLayer> segments;
  std::vector<ViewSpec> views;
  std::vector<std::string> legend;  ///< lines of text at the bottom left
  std::optional<ColorBar> color_bar;  ///< drawn at the right when a mesh has vertex values
  /// Points the cameras must frame; empty: everything drawn. A close-up lists only the
  /// points of the part to show.
  Eigen::Matrix3Xd focus;
};

struct ImageSize {
  int width = 1600;
  int height = 900;
};

/// Where renderScene() put what a reader looks for, in pixels (column from the left, row
/// from the top): for tests, and for a caller that wants to know what shows.
struct RenderLayout {
  struct Marker {
    std::size_t layer = 0, index = 0;  ///< Scene::markers[layer], point index
    /// The view that shows it and labels it: the first in which it is not hidden; when
    /// every view hides it, the first view, where it is drawn faintly.
    std::size_t view = 0;
    bool hidden = false;     ///< hidden in `view` too: drawn faintly there
    Eigen::Vector2d pixel;   ///< its centre in `view`
    Rgb color;               ///< as drawn at its centre when lit head-on (faint: the faint colour)
    double depth = 0.0;      ///< toward the camera of `view`, mm: larger is nearer
  };
  struct Label {
    std::string text;
    std::size_t view = 0;
    double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  ///< its box, as the text renderer measures it
  };
  std::vector<Marker> markers;  ///< every finite point of every layer
  std::vector<Label> labels;
  /// Each view's rectangle in the image, {x0, y0, x1, y1}.
  std::vector<std::array<double, 4>> views;
};

/// The faint colour of a hidden marker of colour @p color (RenderLayout::Marker::color).
Rgb faintColor(const Rgb& color);

/// PNG files encoded and written on threads of their own while the next image is drawn.
/// Encoding an image is work the drawing thread would otherwise
/// do between images, while the machine's other cores wait (docs/rendering.md). Each file
/// is written atomically. Give one to renderScene() or renderBarChart() and wait() for it
/// before reading the files; the destructor waits too, so that no write outlives it.
class ImageWriter {
 public:
  ImageWriter() = default;
  ~ImageWriter();
  ImageWriter(const ImageWriter&) = delete;
  ImageWriter& operator=(const ImageWriter&) = delete;

  /// Encodes @p rgb (@p width x @p height pixels, 3 bytes each, rows from the bottom, as
  /// OpenGL reads them back) and writes it to @p png, on a thread of its own.
  void write(const std::filesystem::path& png, std::vector<std::uint8_t> rgb, int width, int height);

  /// Waits for every write started. @throws the first one's failure (IoError, Error)
  void wait();

 private:
  std::vector<std::future<void>> pending_;
};

/// Renders @p scene to a PNG file, atomically, and says where its markers and labels went.
/// Labels are kept inside their view's panel and off the markers' centres.
/// @throws InvalidArgumentError for an empty scene or a bad size; Error when no
///         OpenGL context can be created; IoError when the file cannot be written.
/// With @p writer, the file is encoded and written on another thread: it is there once
/// writer->wait() returns.
RenderLayout renderScene(const Scene& scene, ImageSize size, const std::filesystem::path& png,
                         ImageWriter* writer = nullptr);

/// Where @p point appears in view @p view of the image renderScene() draws: pixel
/// column from the left and row from the top.
Eigen::Vector2d projectToPixel(const Scene& scene, ImageSize size, std::size_t view, const Eigen::Vector3d& point);

/// One bar of a bar chart.
struct Bar {
  std::string label;
  double value = 0.0;
  double marker = 0.0;       ///< a second value drawn beside the bar (e.g. predicted TRE); NaN for none
  bool highlighted = false;  ///< drawn in the highlight colour
};

/// A bar chart (VTK charts) with a marker series beside the bars.
struct BarChart {
  std::string title;
  std::string x_title;
  std::string y_title;
  std::string bar_legend;
  std::string marker_legend;
  std::vector<Bar> bars;
};

/// Renders @p chart to a PNG file, atomically; with @p writer, as renderScene() does.
void renderBarChart(const BarChart& chart, ImageSize size, const std::filesystem::path& png,
                    ImageWriter* writer = nullptr);

/// A line chart of one or more series over a shared x axis (VTK charts).
struct LineChart {
  struct Series {
    std::string name;
    std::vector<double> x;
    std::vector<double> y;
    Rgb color{0.1, 0.1, 0.1};
  };
  std::string title;
  std::string x_title;
  std::string y_title;
  std::vector<Series> series;
};

/// Renders @p chart to a PNG file, atomically.
void renderLineChart(const LineChart& chart, ImageSize size, const std::filesystem::path& png);

/// The same chart as PNG bytes, for a command that writes it together with other outputs
/// (writeFilesAtomically()).
std::string lineChartPng(const LineChart& chart, ImageSize size);

/// A decoded RGB image, rows from the top.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  ///< width * height * 3
  Rgb at(int column, int row) const;
};

/// Reads a PNG (for checking rendered images). @throws IoError
RgbImage readPng(const std::filesystem::path& png);

}  // namespace osteoscale
