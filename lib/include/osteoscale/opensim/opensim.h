#pragma once
/// @file opensim.h
/// OpenSim models (.osim) as atlases, and the scaled model written back.
///
/// Read: the bodies and their geometry files, every muscle's path points in path order
/// (PathPoint; ConditionalPathPoint with its coordinate and range; MovingPathPoint with
/// its x/y/z_location functions of a coordinate), and the markers. OpenSim 4.x
/// (`socket_parent_frame`) and 3.x (`<body>`) are both read, from the element tree
/// (pugixml). Lengths in an .osim are metres; osteoscale's are mm (docs/opensim.md).
///
/// Written: see scale_tool.h (a model scaled body by body, as OpenSim's Scale Tool does)
/// and fitted_model.h (a model whose bodies follow bone fits).

#include "osteoscale/core/warning.h"
#include "osteoscale/scaling/scaling.h"

#include <Eigen/Core>

#include <array>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace pugi {
class xml_document;
}

namespace osteoscale {

/// A function of one coordinate, as OpenSim stores it: SimmSpline, NaturalCubicSpline,
/// PiecewiseLinearFunction, LinearFunction, Constant, or a MultiplierFunction of one.
struct OsimFunction {
  std::string type;        ///< the element name of the innermost function
  std::vector<double> x;   ///< knots (strictly increasing), metres or radians
  std::vector<double> y;   ///< values at the knots; for LinearFunction, {slope, intercept}
  double multiplier = 1.0; ///< a MultiplierFunction's scale, else 1

  /// The value at @p q, as OpenSim evaluates it (the splines extrapolate linearly).
  double operator()(double q) const;
};

/// One point of a muscle path.
struct OsimPathPoint {
  std::string name;
  std::string type;  ///< "PathPoint", "ConditionalPathPoint" or "MovingPathPoint"
  std::string body;  ///< the body whose frame the location is in
  /// Metres, in the body's frame. A MovingPathPoint's at its coordinates' default values.
  Eigen::Vector3d location = Eigen::Vector3d::Zero();
  std::string coordinate;                      ///< ConditionalPathPoint: the coordinate that switches it
  std::array<double, 2> range{0.0, 0.0};       ///< ConditionalPathPoint: where it is active
  std::array<OsimFunction, 3> moving;          ///< MovingPathPoint: x, y, z location functions
  std::array<std::string, 3> moving_coordinates;
  std::size_t line = 0;
};

struct OsimMuscle {
  std::string name;
  std::string type;  ///< the force's element name, e.g. Millard2012EquilibriumMuscle
  std::vector<OsimPathPoint> points;
  std::size_t line = 0;
};

struct OsimMarker {
  std::string name;
  std::string body;
  Eigen::Vector3d location = Eigen::Vector3d::Zero();  ///< metres, in the body's frame
  std::size_t line = 0;
};

struct OsimGeometry {
  std::string file;  ///< as the model names it
  Eigen::Vector3d scale_factors = Eigen::Vector3d::Ones();
};

struct OsimBody {
  std::string name;
  std::vector<OsimGeometry> geometry;  ///< every mesh attached to the body, in file order
};

/// A parsed model. The document is kept, so that the scaled model is the same tree.
struct OsimModel {
  std::string origin;   ///< the file, for messages
  int version = 0;      ///< OpenSimDocument Version, e.g. 40000
  std::string name;
  std::vector<OsimBody> bodies;
  std::vector<OsimMuscle> muscles;
  std::vector<OsimMarker> markers;
  std::map<std::string, double> coordinate_defaults;  ///< Coordinate default_value by name
  std::shared_ptr<const pugi::xml_document> document;
  std::shared_ptr<const std::string> source;  ///< the text the document was parsed from, for line numbers

  const OsimBody* body(std::string_view body_name) const;
};

/// Parses an .osim document. @throws ParseError naming the file, the line, the muscle or
/// marker and the element: XML that does not parse, no Model, a point with no frame, a
/// frame naming no body, a location that is not three finite numbers, a function with
/// mismatched or unordered knots or of an unsupported type.
OsimModel parseOsimModel(std::string_view text, const std::string& origin);
OsimModel readOsimModel(const std::filesystem::path& path);

/// The model's muscles as an atlas table (mm): each muscle's points in path order, roles
/// origin, via1..., insertion; extra columns `point_types` (the path's element types).
AtlasTable atlasFromModel(const OsimModel& model);

/// An atlas from either kind of file: an OpenSim model (.osim, in metres; declaring
/// another unit is an error) through atlasFromModel(), else an atlas CSV.
AtlasTable readAtlas(const std::filesystem::path& path, std::optional<LengthUnit> declared_unit = std::nullopt);

/// True for a path whose extension is .osim (any case).
bool isOsimPath(const std::filesystem::path& path);

/// Where a body's geometry file is: beside the model, or in its Geometry/ folder, as
/// OpenSim looks. Empty when neither exists.
std::filesystem::path findGeometryFile(const std::filesystem::path& model_path, const std::string& file);

/// The meshes a model written to @p output needs beside it so that OpenSim finds them
/// (docs/opensim.md, "Meshes beside the model"): every file that @p model's bodies name,
/// except those of @p replaced_bodies (their meshes are written by the caller), found
/// beside @p model_path, to be written byte for byte into Geometry/ beside @p output. A
/// file already there with the same bytes is not written again; one with other bytes is
/// kept, with a warning, and so is a mesh found nowhere.
struct ModelGeometryCopies {
  std::vector<std::pair<std::filesystem::path, std::string>> files;  ///< output path, bytes
  std::vector<Warning> warnings;
};
ModelGeometryCopies geometryBesideOutput(const OsimModel& model, const std::filesystem::path& model_path,
                                         const std::filesystem::path& output,
                                         const std::set<std::string>& replaced_bodies = {});

/// Writes @p outputs and the meshes of @p geometry all or nothing (writeFilesAtomically()),
/// making the Geometry folder they go into, and removing it again when the write fails.
void writeModelOutputs(std::vector<std::pair<std::filesystem::path, std::string>> outputs,
                       const ModelGeometryCopies& geometry);

}  // namespace osteoscale
